// MP4 and GIF writers: files decoded back (with libav, and with a GIF parser written here).
#include <sabiom/render/image.hpp>
#include <sabiom/render/video.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

using test::fresh_tmp_dir;
using test::read_file;

constexpr std::array<std::uint8_t, 3> kBackground = {20, 40, 200};
constexpr std::array<std::uint8_t, 3> kSquare = {240, 200, 30};

// A square of side h/3 moving right by 3 px a frame over a blue background.
struct MovingSquare {
  int width, height;
  [[nodiscard]] int side() const { return height / 3; }
  [[nodiscard]] int left(int f) const { return 2 + 3 * f; }
  [[nodiscard]] int top() const { return height / 3; }
  [[nodiscard]] std::vector<std::uint8_t> frame(int f) const {
    std::vector<std::uint8_t> px(static_cast<std::size_t>(width) * height * 4);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        const bool in = x >= left(f) && x < left(f) + side() && y >= top() && y < top() + side();
        const auto& c = in ? kSquare : kBackground;
        std::uint8_t* p = px.data() + 4 * (static_cast<std::size_t>(y) * width + x);
        p[0] = c[0];
        p[1] = c[1];
        p[2] = c[2];
        p[3] = 255;
      }
    }
    return px;
  }
  [[nodiscard]] std::array<int, 2> centre(int f) const {
    return {left(f) + side() / 2, top() + side() / 2};
  }
};

struct Decoded {
  std::string codec;
  int width = 0, height = 0;
  double fps = 0;
  std::vector<std::vector<std::uint8_t>> rgba;  // each frame, width x height x 4
};

// Decodes every frame of a movie with libav into RGBA.
Decoded decode(const std::string& path) {
  Decoded out;
  AVFormatContext* fmt = nullptr;
  if (avformat_open_input(&fmt, path.c_str(), nullptr, nullptr) < 0) {
    ADD_FAILURE() << "libav cannot open " << path;
    return out;
  }
  EXPECT_GE(avformat_find_stream_info(fmt, nullptr), 0);
  const AVCodec* dec = nullptr;
  const int si = av_find_best_stream(fmt, AVMEDIA_TYPE_VIDEO, -1, -1, &dec, 0);
  if (si < 0 || dec == nullptr) {
    ADD_FAILURE() << "no video stream in " << path;
    avformat_close_input(&fmt);
    return out;
  }
  AVStream* st = fmt->streams[si];
  out.codec = avcodec_get_name(st->codecpar->codec_id);
  out.width = st->codecpar->width;
  out.height = st->codecpar->height;
  out.fps = st->avg_frame_rate.den != 0 ? av_q2d(st->avg_frame_rate) : 0;
  AVCodecContext* c = avcodec_alloc_context3(dec);
  avcodec_parameters_to_context(c, st->codecpar);
  EXPECT_GE(avcodec_open2(c, dec, nullptr), 0);
  AVPacket* pkt = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  SwsContext* sws = nullptr;
  auto drain = [&] {
    while (avcodec_receive_frame(c, frame) >= 0) {
      sws = sws_getCachedContext(
          sws, frame->width, frame->height, static_cast<AVPixelFormat>(frame->format), frame->width,
          frame->height, AV_PIX_FMT_RGBA, SWS_POINT, nullptr, nullptr, nullptr);
      if (frame->format == AV_PIX_FMT_YUV420P) {
        sws_setColorspaceDetails(sws, sws_getCoefficients(SWS_CS_ITU709), 0,
                                 sws_getCoefficients(SWS_CS_ITU709), 1, 0, 1 << 16, 1 << 16);
      }
      std::vector<std::uint8_t> rgba(static_cast<std::size_t>(frame->width) * frame->height * 4);
      std::uint8_t* dst[1] = {rgba.data()};
      const int stride[1] = {frame->width * 4};
      sws_scale(sws, frame->data, frame->linesize, 0, frame->height, dst, stride);
      out.rgba.push_back(std::move(rgba));
      av_frame_unref(frame);
    }
  };
  while (av_read_frame(fmt, pkt) >= 0) {
    if (pkt->stream_index == si) {
      avcodec_send_packet(c, pkt);
      drain();
    }
    av_packet_unref(pkt);
  }
  avcodec_send_packet(c, nullptr);
  drain();
  sws_freeContext(sws);
  av_frame_free(&frame);
  av_packet_free(&pkt);
  avcodec_free_context(&c);
  avformat_close_input(&fmt);
  return out;
}

int channel_error(const std::vector<std::uint8_t>& rgba, int width, int x, int y,
                  const std::array<std::uint8_t, 3>& want) {
  const std::uint8_t* p = rgba.data() + 4 * (static_cast<std::size_t>(y) * width + x);
  int e = 0;
  for (int c = 0; c < 3; ++c) e = std::max(e, std::abs(int{p[c]} - int{want[c]}));
  return e;
}

void write_square(FrameWriter& w, const MovingSquare& sq, int frames) {
  for (int f = 0; f < frames; ++f) w.write(sq.frame(f).data(), sq.width, sq.height);
  w.finish();
}

void expect_square_frames(const Decoded& d, const MovingSquare& sq, int frames) {
  ASSERT_EQ(static_cast<int>(d.rgba.size()), frames);
  for (int f = 0; f < frames; ++f) {
    const auto [cx, cy] = sq.centre(f);
    EXPECT_LE(channel_error(d.rgba[f], d.width, cx, cy, kSquare), 24) << "frame " << f;
    EXPECT_LE(channel_error(d.rgba[f], d.width, d.width - 3, 2, kBackground), 24) << "frame " << f;
    // Where the square was 4 frames ago (it moved 12 px since) is background again.
    if (f >= 4) {
      EXPECT_LE(channel_error(d.rgba[f], d.width, sq.left(f - 4) + 1, cy, kBackground), 24)
          << "frame " << f;
    }
  }
}

TEST(Video, Mp4DecodesToTheFramesWritten) {
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "square.mp4").string();
  const MovingSquare sq{96, 48};
  MovieOptions o;
  o.fps = 24;
  VideoWriter w(path, sq.width, sq.height, o);
  EXPECT_EQ(w.encoder(), h264_available() ? "libx264" : "mpeg4");
  write_square(w, sq, 12);
  EXPECT_EQ(w.frames(), 12);
  const Decoded d = decode(path);
  EXPECT_EQ(d.codec, h264_available() ? "h264" : "mpeg4");
  EXPECT_EQ(d.width, 96);
  EXPECT_EQ(d.height, 48);
  EXPECT_NEAR(d.fps, 24, 1e-6);
  expect_square_frames(d, sq, 12);
}

TEST(Video, Mp4OddSizeIsPaddedToEven) {
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "odd.mp4").string();
  const MovingSquare sq{63, 47};
  VideoWriter w(path, sq.width, sq.height);
  EXPECT_EQ(w.coded_width(), 64);
  EXPECT_EQ(w.coded_height(), 48);
  write_square(w, sq, 5);
  const Decoded d = decode(path);
  EXPECT_EQ(d.width, 64);
  EXPECT_EQ(d.height, 48);
  expect_square_frames(d, sq, 5);
  // The padding repeats the last column: background, not black.
  ASSERT_FALSE(d.rgba.empty());
  EXPECT_LE(channel_error(d.rgba[0], d.width, 63, 2, kBackground), 24);
  EXPECT_LE(channel_error(d.rgba[0], d.width, 30, 47, kBackground), 24);
}

TEST(Video, Mpeg4Encoder) {
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "square.mp4").string();
  const MovingSquare sq{96, 48};
  MovieOptions o;
  o.codec = VideoCodec::Mpeg4;
  o.fps = 29.97;
  VideoWriter w(path, sq.width, sq.height, o);
  EXPECT_EQ(w.encoder(), "mpeg4");
  write_square(w, sq, 8);
  const Decoded d = decode(path);
  EXPECT_EQ(d.codec, "mpeg4");
  EXPECT_NEAR(d.fps, 29.97, 1e-6);
  expect_square_frames(d, sq, 8);
}

// The top-level MP4 boxes in file order.
std::vector<std::string> mp4_boxes(const std::string& bytes) {
  std::vector<std::string> boxes;
  std::size_t pos = 0;
  while (pos + 8 <= bytes.size()) {
    std::uint64_t size = 0;
    for (int i = 0; i < 4; ++i) size = size << 8 | static_cast<std::uint8_t>(bytes[pos + i]);
    boxes.push_back(bytes.substr(pos + 4, 4));
    if (size == 1 && pos + 16 <= bytes.size()) {
      size = 0;
      for (int i = 8; i < 16; ++i) size = size << 8 | static_cast<std::uint8_t>(bytes[pos + i]);
    }
    if (size < 8) break;
    pos += size;
  }
  return boxes;
}

TEST(Video, FaststartPutsTheIndexFirst) {
  const auto dir = fresh_tmp_dir();
  const MovingSquare sq{64, 48};
  for (bool fast : {true, false}) {
    const std::string path = (dir / (fast ? "fast.mp4" : "slow.mp4")).string();
    MovieOptions o;
    o.faststart = fast;
    VideoWriter w(path, sq.width, sq.height, o);
    write_square(w, sq, 4);
    const auto boxes = mp4_boxes(read_file(path));
    const auto moov = std::find(boxes.begin(), boxes.end(), "moov");
    const auto mdat = std::find(boxes.begin(), boxes.end(), "mdat");
    ASSERT_NE(moov, boxes.end());
    ASSERT_NE(mdat, boxes.end());
    EXPECT_EQ(boxes.front(), "ftyp");
    EXPECT_EQ(moov < mdat, fast) << path;
  }
}

TEST(Video, OutputIsDeterministic) {
  const auto dir = fresh_tmp_dir();
  const MovingSquare sq{64, 48};
  for (const char* ext : {".mp4", ".gif"}) {
    std::string bytes[2];
    for (int run = 0; run < 2; ++run) {
      const std::string path = (dir / ("run" + std::to_string(run) + ext)).string();
      auto w = open_movie(path, sq.width, sq.height);
      write_square(*w, sq, 6);
      bytes[run] = read_file(path);
    }
    EXPECT_FALSE(bytes[0].empty());
    EXPECT_TRUE(bytes[0] == bytes[1]) << ext << " differs between two runs";
  }
}

TEST(Video, ErrorsNameTheFile) {
  const auto dir = fresh_tmp_dir();
  const std::string missing = (dir / "no" / "such" / "dir" / "x.mp4").string();
  test::expect_error([&] { VideoWriter w(missing, 64, 48); }, {missing, "cannot open"});
  const std::string missing_gif = (dir / "no" / "x.gif").string();
  test::expect_error([&] { GifWriter w(missing_gif, 64, 48); }, {missing_gif, "cannot open"});
  const std::string path = (dir / "a.mp4").string();
  MovieOptions bad;
  bad.crf = 60;
  test::expect_error([&] { VideoWriter w(path, 64, 48, bad); }, {path, "crf 60"});
  bad = {};
  bad.fps = 0;
  test::expect_error([&] { VideoWriter w(path, 64, 48, bad); }, {path, "frame rate"});
  bad = {};
  bad.preset = "warp";
  test::expect_error([&] { VideoWriter w(path, 64, 48, bad); }, {path, "warp"});
  test::expect_error([&] { (void)open_movie((dir / "a.avi").string(), 64, 48); },
                     {"a.avi", ".avi"});
  VideoWriter w(path, 64, 48);
  const std::vector<std::uint8_t> small(32 * 32 * 4, 0);
  test::expect_error([&] { w.write(small.data(), 32, 32); }, {path, "32 x 32", "64 x 48"});
  EXPECT_EQ(parse_video_codec("libx264"), VideoCodec::H264);
  test::expect_error([] { (void)parse_video_codec("vp9"); }, {"vp9"});
  const std::string empty = (dir / "empty.gif").string();
  GifWriter g(empty, 8, 8);
  test::expect_error([&] { g.finish(); }, {empty, "no frames"});
}

// ---------------------------------------------------------------------------------------------
// GIF, parsed here

struct GifFrame {
  int left = 0, top = 0, width = 0, height = 0, delay_cs = 0;
  std::vector<gif::Rgb> palette;  // the local or the global table
  int min_code_size = 0;
  std::vector<std::uint8_t> lzw;  // the sub-blocks joined
};

struct GifFile {
  std::string signature;
  int width = 0, height = 0;
  std::vector<gif::Rgb> global;
  int loop = -1;  // -1: no NETSCAPE2.0 block
  std::vector<GifFrame> frames;
  bool trailer = false;
};

GifFile parse_gif(const std::string& b) {
  GifFile g;
  std::size_t p = 0;
  auto u8 = [&]() -> int { return p < b.size() ? static_cast<std::uint8_t>(b[p++]) : -1; };
  auto u16 = [&] {
    const int lo = u8();
    return lo | (u8() << 8);
  };
  auto table = [&](int bits) {
    std::vector<gif::Rgb> t(std::size_t{1} << bits);
    for (auto& c : t) {
      c.r = static_cast<std::uint8_t>(u8());
      c.g = static_cast<std::uint8_t>(u8());
      c.b = static_cast<std::uint8_t>(u8());
    }
    return t;
  };
  auto sub_blocks = [&] {
    std::string data;
    for (int n = u8(); n > 0; n = u8()) {
      data += b.substr(p, n);
      p += n;
    }
    return data;
  };
  g.signature = b.substr(0, 6);
  p = 6;
  g.width = u16();
  g.height = u16();
  const int packed = u8();
  p += 2;
  if (packed & 0x80) g.global = table((packed & 7) + 1);
  int delay = 0;
  while (p < b.size()) {
    const int block = u8();
    if (block == 0x3b) {
      g.trailer = true;
      break;
    }
    if (block == 0x21) {
      const int label = u8();
      if (label == 0xf9) {
        const std::string d = sub_blocks();
        if (d.size() == 4)
          delay = static_cast<std::uint8_t>(d[1]) | static_cast<std::uint8_t>(d[2]) << 8;
      } else if (label == 0xff) {
        const int n = u8();
        const std::string app = b.substr(p, n);
        p += n;
        const std::string d = sub_blocks();
        if (app == "NETSCAPE2.0" && d.size() == 3 && d[0] == 1)
          g.loop = static_cast<std::uint8_t>(d[1]) | static_cast<std::uint8_t>(d[2]) << 8;
      } else {
        sub_blocks();
      }
    } else if (block == 0x2c) {
      GifFrame f;
      f.left = u16();
      f.top = u16();
      f.width = u16();
      f.height = u16();
      const int fp = u8();
      f.palette = (fp & 0x80) ? table((fp & 7) + 1) : g.global;
      f.delay_cs = delay;
      f.min_code_size = u8();
      const std::string d = sub_blocks();
      f.lzw.assign(d.begin(), d.end());
      g.frames.push_back(std::move(f));
    } else {
      ADD_FAILURE() << "unknown GIF block 0x" << std::hex << block << " at " << std::dec << p - 1;
      break;
    }
  }
  return g;
}

// A plain GIF LZW decoder.
std::vector<std::uint8_t> lzw_decode(const std::vector<std::uint8_t>& data, int min_code_size) {
  const int clear = 1 << min_code_size, eoi = clear + 1;
  std::vector<int> prefix(4096, -1);
  std::vector<std::uint8_t> suffix(4096, 0);
  for (int i = 0; i < clear; ++i) suffix[i] = static_cast<std::uint8_t>(i);
  int code_size = min_code_size + 1, next = eoi + 1, prev = -1;
  std::size_t bitpos = 0;
  std::vector<std::uint8_t> out, s;
  auto expand = [&](int code) {
    s.clear();
    for (int c = code; c >= 0; c = prefix[c]) s.push_back(suffix[c]);
    std::reverse(s.begin(), s.end());
  };
  for (;;) {
    if (bitpos + code_size > data.size() * 8) {
      ADD_FAILURE() << "LZW data ends without an end code";
      break;
    }
    int code = 0;
    for (int i = 0; i < code_size; ++i, ++bitpos)
      code |= ((data[bitpos / 8] >> (bitpos % 8)) & 1) << i;
    if (code == clear) {
      code_size = min_code_size + 1;
      next = eoi + 1;
      prev = -1;
      continue;
    }
    if (code == eoi) break;
    if (prev < 0) {
      if (code >= clear) {
        ADD_FAILURE() << "LZW: first code " << code << " is not a literal";
        break;
      }
      out.push_back(static_cast<std::uint8_t>(code));
      prev = code;
      continue;
    }
    if (code < next) {
      expand(code);
      if (next < 4096) {
        prefix[next] = prev;
        suffix[next] = s.front();
        ++next;
      }
    } else if (code == next) {
      expand(prev);
      s.push_back(s.front());
      if (next < 4096) {
        prefix[next] = prev;
        suffix[next] = s.front();
        ++next;
      }
    } else {
      ADD_FAILURE() << "LZW: code " << code << " beyond the table (" << next << ")";
      break;
    }
    out.insert(out.end(), s.begin(), s.end());
    if (next >= (1 << code_size) && code_size < 12) ++code_size;
    prev = code;
  }
  return out;
}

TEST(Gif, FileStructureAndFirstFrame) {
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "square.gif").string();
  const MovingSquare sq{50, 30};
  MovieOptions o;
  o.fps = 30;
  o.loop = 0;
  GifWriter w(path, sq.width, sq.height, o);
  write_square(w, sq, 7);
  const GifFile g = parse_gif(read_file(path));
  EXPECT_EQ(g.signature, "GIF89a");
  EXPECT_EQ(g.width, 50);
  EXPECT_EQ(g.height, 30);
  EXPECT_EQ(g.loop, 0);
  EXPECT_TRUE(g.trailer);
  EXPECT_FALSE(g.global.empty());
  ASSERT_EQ(g.frames.size(), 7u);
  // 30 fps in whole centiseconds: round(100 i / 30) differenced, 3, 4, 3, 3, 4, 3, 3 (sum 23).
  const std::vector<int> delays = {3, 4, 3, 3, 4, 3, 3};
  for (std::size_t f = 0; f < g.frames.size(); ++f) {
    EXPECT_EQ(g.frames[f].delay_cs, delays[f]) << "frame " << f;
    EXPECT_EQ(g.frames[f].width, 50);
    EXPECT_EQ(g.frames[f].height, 30);
  }
  // Two colours only: the palette holds them exactly, and every pixel decodes to its input.
  for (int f : {0, 6}) {
    const std::vector<std::uint8_t> idx = lzw_decode(g.frames[f].lzw, g.frames[f].min_code_size);
    ASSERT_EQ(idx.size(), 50u * 30u);
    const std::vector<std::uint8_t> in = sq.frame(f);
    int wrong = 0;
    for (std::size_t i = 0; i < idx.size(); ++i) {
      ASSERT_LT(idx[i], g.frames[f].palette.size());
      const gif::Rgb c = g.frames[f].palette[idx[i]];
      wrong += c.r != in[4 * i] || c.g != in[4 * i + 1] || c.b != in[4 * i + 2];
    }
    EXPECT_EQ(wrong, 0) << "frame " << f;
  }
}

// A smooth gradient with far more than 256 colours.
std::vector<std::uint8_t> gradient(int width, int height, int shift) {
  std::vector<std::uint8_t> px(static_cast<std::size_t>(width) * height * 4);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      std::uint8_t* p = px.data() + 4 * (static_cast<std::size_t>(y) * width + x);
      p[0] = static_cast<std::uint8_t>((x * 255) / (width - 1));
      p[1] = static_cast<std::uint8_t>((y * 255) / (height - 1));
      p[2] = static_cast<std::uint8_t>((x + y + shift) % 256);
      p[3] = 255;
    }
  }
  return px;
}

TEST(Gif, PerFramePaletteMapsToTheNearestEntry) {
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "gradient.gif").string();
  MovieOptions o;
  o.palette = GifPalette::PerFrame;
  o.loop = 3;
  GifWriter w(path, 120, 90, o);
  for (int f = 0; f < 3; ++f) w.write(gradient(120, 90, 40 * f).data(), 120, 90);
  w.finish();
  const GifFile g = parse_gif(read_file(path));
  EXPECT_TRUE(g.global.empty());
  EXPECT_EQ(g.loop, 3);
  ASSERT_EQ(g.frames.size(), 3u);
  for (int f = 0; f < 3; ++f) {
    const std::vector<std::uint8_t> in = gradient(120, 90, 40 * f);
    const std::vector<std::uint8_t> idx = lzw_decode(g.frames[f].lzw, g.frames[f].min_code_size);
    // Each stored index is the nearest palette entry to the input (ties: the lower index) ...
    const auto& pal = g.frames[f].palette;
    int wrong = 0;
    for (std::size_t i = 0; i < idx.size(); ++i) {
      int best = 0, best_d = 1 << 30;
      for (std::size_t k = 0; k < pal.size(); ++k) {
        const int dr = pal[k].r - in[4 * i], dg = pal[k].g - in[4 * i + 1],
                  db = pal[k].b - in[4 * i + 2];
        if (dr * dr + dg * dg + db * db < best_d) {
          best_d = dr * dr + dg * dg + db * db;
          best = static_cast<int>(k);
        }
      }
      wrong += idx[i] != best;
    }
    EXPECT_EQ(wrong, 0) << "frame " << f;
    // ... and its colours stay near the input.
    double sq = 0;
    for (std::size_t i = 0; i < idx.size(); ++i) {
      const gif::Rgb c = g.frames[f].palette[idx[i]];
      const double d[3] = {static_cast<double>(c.r) - in[4 * i],
                           static_cast<double>(c.g) - in[4 * i + 1],
                           static_cast<double>(c.b) - in[4 * i + 2]};
      sq += d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    }
    EXPECT_LT(std::sqrt(sq / (3.0 * idx.size())), 12.0) << "frame " << f;
  }
}

TEST(Gif, LibavDecodesTheFrames) {
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "square.gif").string();
  const MovingSquare sq{64, 40};
  GifWriter w(path, sq.width, sq.height);
  write_square(w, sq, 6);
  const Decoded d = decode(path);
  EXPECT_EQ(d.codec, "gif");
  EXPECT_EQ(d.width, 64);
  EXPECT_EQ(d.height, 40);
  ASSERT_EQ(d.rgba.size(), 6u);
  for (int f = 0; f < 6; ++f) {
    const std::vector<std::uint8_t> in = sq.frame(f);
    int wrong = 0;
    for (std::size_t i = 0; i < in.size(); i += 4)
      wrong +=
          d.rgba[f][i] != in[i] || d.rgba[f][i + 1] != in[i + 1] || d.rgba[f][i + 2] != in[i + 2];
    EXPECT_EQ(wrong, 0) << "frame " << f;
  }
}

TEST(Gif, LzwRoundTripsThroughTableResets) {
  std::mt19937 rng(7);
  for (int bits : {2, 4, 8}) {
    std::vector<std::uint8_t> idx(150000);
    // Runs and noise: long strings fill the table, noise resets it often.
    for (std::size_t i = 0; i < idx.size(); ++i)
      idx[i] = static_cast<std::uint8_t>((i / 2000) % 2 ? rng() % (1u << bits) : (i / 7) % 3);
    const auto code = gif::lzw_encode(idx, bits);
    EXPECT_EQ(lzw_decode(code, bits), idx) << "min code size " << bits;
    EXPECT_LT(code.size(), idx.size());
  }
  const std::vector<std::uint8_t> one = {1};
  EXPECT_EQ(lzw_decode(gif::lzw_encode(one, 2), 2), one);
}

TEST(Gif, MedianCutKeepsFewColoursExactly) {
  gif::Histogram h;
  const std::vector<std::uint8_t> px = {10, 20,  30, 255, 10, 20,  30,  255, 200, 100,
                                        0,  255, 0,  0,   0,  255, 255, 255, 255, 255};
  h.add(px.data(), 5);
  auto pal = h.median_cut(256);
  ASSERT_EQ(pal.size(), 4u);
  for (const gif::Rgb c :
       {gif::Rgb{10, 20, 30}, gif::Rgb{200, 100, 0}, gif::Rgb{0, 0, 0}, gif::Rgb{255, 255, 255}})
    EXPECT_NE(std::find(pal.begin(), pal.end(), c), pal.end());
  EXPECT_EQ(h.median_cut(2).size(), 2u);
}

TEST(Gif, OrderedDitheringMixesNeighbouringEntries) {
  const std::vector<gif::Rgb> palette = {{0, 0, 0}, {64, 64, 64}, {255, 255, 255}};
  std::vector<std::uint8_t> grey(16 * 16 * 4, 32);
  for (std::size_t i = 3; i < grey.size(); i += 4) grey[i] = 255;
  const auto plain = gif::map_to_palette(grey.data(), 16, 16, palette, false);
  const auto dithered = gif::map_to_palette(grey.data(), 16, 16, palette, true);
  auto count = [](const std::vector<std::uint8_t>& v, int k) {
    return std::count(v.begin(), v.end(), static_cast<std::uint8_t>(k));
  };
  EXPECT_EQ(count(plain, 0), 256);  // 32 is as near to 0 as to 64: ties go to the first entry
  EXPECT_GT(count(dithered, 0), 40);
  EXPECT_GT(count(dithered, 1), 40);
  EXPECT_EQ(count(dithered, 2), 0);
}

TEST(Video, MovieSetWritesTheSameFramesToMp4AndGif) {
  const auto dir = fresh_tmp_dir();
  const std::string mp4 = (dir / "both.mp4").string(), gif = (dir / "both.gif").string();
  const MovingSquare sq{64, 48};
  MovieSet set({mp4, gif}, sq.width, sq.height);
  for (int f = 0; f < 5; ++f) {
    Image img(sq.width, sq.height);
    const auto px = sq.frame(f);
    std::copy(px.begin(), px.end(), img.bytes());
    set.write(img);
  }
  set.finish();
  EXPECT_EQ(set.frames(), 5);
  expect_square_frames(decode(mp4), sq, 5);
  EXPECT_EQ(parse_gif(read_file(gif)).frames.size(), 5u);
  expect_square_frames(decode(gif), sq, 5);
}

}  // namespace
}  // namespace sabiom
