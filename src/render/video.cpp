#include <sabiom/core/error.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/video.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <array>
#include <cassert>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

namespace sabiom {

const char* to_string(VideoCodec codec) {
  switch (codec) {
    case VideoCodec::Auto:
      return "auto";
    case VideoCodec::H264:
      return "h264";
    case VideoCodec::Mpeg4:
      return "mpeg4";
  }
  return "?";
}

VideoCodec parse_video_codec(const std::string& text) {
  std::string t = text;
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (t == "auto") return VideoCodec::Auto;
  if (t == "h264" || t == "x264" || t == "libx264" || t == "avc") return VideoCodec::H264;
  if (t == "mpeg4") return VideoCodec::Mpeg4;
  throw Error("video codec '" + text + "': choose auto, h264 or mpeg4");
}

namespace {

std::string av_error(int err) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(err, buf, sizeof buf);
  return buf;
}

void check_frame_size(const std::string& path, int width, int height, int w, int h) {
  if (w != width || h != height) {
    std::ostringstream s;
    s << "frame of " << w << " x " << h << " pixels, the movie is " << width << " x " << height;
    throw file_error(path, s.str());
  }
}

void check_common(const std::string& path, int width, int height, const MovieOptions& o) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384) {
    std::ostringstream s;
    s << "frame size " << width << " x " << height << " outside 1-16384 pixels";
    throw file_error(path, s.str());
  }
  if (!(o.fps > 0) || !std::isfinite(o.fps) || o.fps > 1000) {
    std::ostringstream s;
    s << "frame rate " << o.fps << " fps outside (0, 1000]";
    throw file_error(path, s.str());
  }
}

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace

void FrameWriter::write(const Image& image) { write(image.bytes(), image.width(), image.height()); }

// ---------------------------------------------------------------------------------------------
// MP4 through libav

bool h264_available() { return avcodec_find_encoder_by_name("libx264") != nullptr; }

struct VideoWriter::Impl {
  std::string path;
  int width = 0, height = 0, cw = 0, ch = 0;
  MovieOptions opt;
  std::string encoder;
  AVFormatContext* fmt = nullptr;
  AVCodecContext* enc = nullptr;
  AVStream* stream = nullptr;
  SwsContext* sws = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* pkt = nullptr;
  std::vector<std::uint8_t> padded;
  int frames = 0;
  bool finished = false;

  ~Impl() { release(); }

  void release() {
    sws_freeContext(sws);
    sws = nullptr;
    av_frame_free(&frame);
    av_packet_free(&pkt);
    avcodec_free_context(&enc);
    if (fmt != nullptr) {
      if (fmt->pb != nullptr) avio_closep(&fmt->pb);
      avformat_free_context(fmt);
      fmt = nullptr;
    }
  }

  [[noreturn]] void fail(const std::string& what, int err) {
    release();
    throw file_error(path, err != 0 ? what + ": " + av_error(err) : what);
  }

  void encode(const AVFrame* f) {
    int err = avcodec_send_frame(enc, f);
    if (err < 0) fail("cannot encode frame " + std::to_string(frames), err);
    for (;;) {
      err = avcodec_receive_packet(enc, pkt);
      if (err == AVERROR(EAGAIN) || err == AVERROR_EOF) return;
      if (err < 0) fail("cannot encode frame " + std::to_string(frames), err);
      av_packet_rescale_ts(pkt, enc->time_base, stream->time_base);
      pkt->stream_index = stream->index;
      err = av_interleaved_write_frame(fmt, pkt);
      if (err < 0) fail("cannot write", err);
    }
  }

  void open_container() {
    int err = avformat_alloc_output_context2(&fmt, nullptr, nullptr, path.c_str());
    if (err < 0 || fmt == nullptr) {
      fmt = nullptr;
      err = avformat_alloc_output_context2(&fmt, nullptr, "mp4", path.c_str());
      if (err < 0 || fmt == nullptr) fail("cannot set up the MP4 container", err);
    }
  }

  // libx264 unless the options ask for MPEG-4 (or for H.264 that this libav lacks).
  const AVCodec* find_codec() {
    const AVCodec* codec = nullptr;
    if (opt.codec != VideoCodec::Mpeg4) codec = avcodec_find_encoder_by_name("libx264");
    if (codec == nullptr && opt.codec == VideoCodec::H264)
      fail(
          "the H.264 encoder libx264 is missing from this libav (install libavcodec with x264, "
          "or choose the mpeg4 codec)",
          0);
    if (codec == nullptr) codec = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
    if (codec == nullptr) fail("neither libx264 nor the MPEG-4 encoder is in this libav", 0);
    encoder = codec->name;
    return codec;
  }

  void open_encoder(const AVCodec* codec) {
    const bool x264 = encoder == "libx264";
    stream = avformat_new_stream(fmt, nullptr);
    enc = avcodec_alloc_context3(codec);
    if (stream == nullptr || enc == nullptr) fail("out of memory", AVERROR(ENOMEM));
    const AVRational rate = av_d2q(opt.fps, 100000);
    AVCodecContext* c = enc;
    c->width = cw;
    c->height = ch;
    c->pix_fmt = AV_PIX_FMT_YUV420P;
    c->time_base = av_inv_q(rate);
    c->framerate = rate;
    c->sample_aspect_ratio = AVRational{1, 1};
    c->gop_size = std::max(1, static_cast<int>(std::lround(2 * opt.fps)));
    c->color_range = AVCOL_RANGE_MPEG;
    c->colorspace = AVCOL_SPC_BT709;
    c->color_primaries = AVCOL_PRI_BT709;
    c->color_trc = AVCOL_TRC_BT709;
    c->flags |= AV_CODEC_FLAG_BITEXACT;
    if (fmt->oformat->flags & AVFMT_GLOBALHEADER) c->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    if (x264) {
      av_opt_set(c->priv_data, "preset", opt.preset.c_str(), 0);
      av_opt_set_double(c->priv_data, "crf", opt.crf, 0);
    } else {
      const int q = std::clamp(static_cast<int>(std::lround(opt.crf / 4.0)), 2, 31);
      c->flags |= AV_CODEC_FLAG_QSCALE;
      c->global_quality = FF_QP2LAMBDA * q;
      c->max_b_frames = 0;
    }
    int err = avcodec_open2(c, codec, nullptr);
    if (err < 0) fail("cannot open the " + encoder + " encoder", err);
    err = avcodec_parameters_from_context(stream->codecpar, c);
    if (err < 0) fail("cannot set the stream parameters", err);
    stream->time_base = c->time_base;
    stream->avg_frame_rate = rate;
  }

  void write_header() {
    int err = avio_open(&fmt->pb, path.c_str(), AVIO_FLAG_WRITE);
    if (err < 0) fail("cannot open for writing", err);
    fmt->flags |= AVFMT_FLAG_BITEXACT;
    AVDictionary* mux = nullptr;
    if (opt.faststart) av_dict_set(&mux, "movflags", "+faststart", 0);
    err = avformat_write_header(fmt, &mux);
    av_dict_free(&mux);
    if (err < 0) fail("cannot write the header", err);
  }

  // The YUV frame and the RGBA to BT.709 conversion.
  void make_frame() {
    frame = av_frame_alloc();
    pkt = av_packet_alloc();
    if (frame == nullptr || pkt == nullptr) fail("out of memory", AVERROR(ENOMEM));
    frame->format = AV_PIX_FMT_YUV420P;
    frame->width = cw;
    frame->height = ch;
    frame->color_range = AVCOL_RANGE_MPEG;
    frame->colorspace = AVCOL_SPC_BT709;
    frame->color_primaries = AVCOL_PRI_BT709;
    frame->color_trc = AVCOL_TRC_BT709;
    const int err = av_frame_get_buffer(frame, 0);
    if (err < 0) fail("cannot allocate a frame", err);
    sws = sws_getContext(cw, ch, AV_PIX_FMT_RGBA, cw, ch, AV_PIX_FMT_YUV420P,
                         SWS_BILINEAR | SWS_ACCURATE_RND | SWS_BITEXACT, nullptr, nullptr, nullptr);
    if (sws == nullptr) fail("cannot set up the colour conversion", 0);
    // sRGB-ish input (full range) to BT.709 limited-range YUV, as tagged above.
    const int* bt709 = sws_getCoefficients(SWS_CS_ITU709);
    sws_setColorspaceDetails(sws, bt709, 1, bt709, 0, 0, 1 << 16, 1 << 16);
  }
};

VideoWriter::VideoWriter(const std::string& path, int width, int height,
                         const MovieOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.width = width;
  m.height = height;
  m.opt = options;
  check_common(path, width, height, options);
  if (options.crf < 0 || options.crf > 51)
    throw file_error(path, "crf " + std::to_string(options.crf) + " outside 0-51");
  static const std::array<const char*, 10> presets = {
      "ultrafast", "superfast", "veryfast", "faster",   "fast",
      "medium",    "slow",      "slower",   "veryslow", "placebo"};
  if (std::find(presets.begin(), presets.end(), options.preset) == presets.end())
    throw file_error(path, "x264 preset '" + options.preset +
                               "': choose ultrafast, superfast, veryfast, faster, fast, medium, "
                               "slow, slower, veryslow or placebo");
  m.cw = width + (width & 1);
  m.ch = height + (height & 1);
  // libx264 and the muxer are chatty at the default level: keep errors only.
  if (av_log_get_level() == AV_LOG_INFO) av_log_set_level(AV_LOG_ERROR);

  m.open_container();
  m.open_encoder(m.find_codec());
  m.write_header();
  m.make_frame();
  if (m.cw != width || m.ch != height)
    m.padded.assign(static_cast<std::size_t>(m.cw) * m.ch * 4, 0);
}

VideoWriter::~VideoWriter() {
  try {
    finish();
  } catch (const std::exception&) {
    // finish() reports errors to callers that ask; a destructor cannot.
  }
}

void VideoWriter::write(const std::uint8_t* rgba, int width, int height) {
  Impl& m = *impl_;
  if (m.finished) throw file_error(m.path, "write after finish");
  check_frame_size(m.path, m.width, m.height, width, height);
  assert(rgba != nullptr);
  const std::uint8_t* src = rgba;
  if (!m.padded.empty()) {
    // Repeat the last column and row into the padding.
    const std::size_t row = static_cast<std::size_t>(m.width) * 4;
    const std::size_t crow = static_cast<std::size_t>(m.cw) * 4;
    for (int y = 0; y < m.ch; ++y) {
      const std::uint8_t* s = rgba + static_cast<std::size_t>(std::min(y, m.height - 1)) * row;
      std::uint8_t* d = m.padded.data() + static_cast<std::size_t>(y) * crow;
      std::memcpy(d, s, row);
      if (m.cw != m.width) std::memcpy(d + row, s + row - 4, 4);
    }
    src = m.padded.data();
  }
  int err = av_frame_make_writable(m.frame);
  if (err < 0) m.fail("cannot write frame " + std::to_string(m.frames), err);
  const std::uint8_t* planes[1] = {src};
  const int strides[1] = {m.cw * 4};
  sws_scale(m.sws, planes, strides, 0, m.ch, m.frame->data, m.frame->linesize);
  m.frame->pts = m.frames;
  m.encode(m.frame);
  ++m.frames;
}

void VideoWriter::finish() {
  Impl& m = *impl_;
  if (m.finished) return;
  m.finished = true;
  if (m.fmt == nullptr) return;
  if (m.frames == 0) m.fail("no frames were written", 0);
  m.encode(nullptr);
  int err = av_write_trailer(m.fmt);
  if (err < 0) m.fail("cannot finish the file", err);
  err = avio_closep(&m.fmt->pb);
  if (err < 0) m.fail("cannot close", err);
  m.release();
}

const std::string& VideoWriter::path() const { return impl_->path; }
int VideoWriter::frames() const { return impl_->frames; }
const std::string& VideoWriter::encoder() const { return impl_->encoder; }
int VideoWriter::coded_width() const { return impl_->cw; }
int VideoWriter::coded_height() const { return impl_->ch; }

// ---------------------------------------------------------------------------------------------
// GIF

namespace gif {

namespace {

constexpr int kBins = 1 << 15;

int bin_of(std::uint8_t r, std::uint8_t g, std::uint8_t b) {
  return ((r >> 3) << 10) | ((g >> 3) << 5) | (b >> 3);
}

struct Entry {
  int bin;
  std::uint64_t count;
  std::array<double, 3> mean;
};

Rgb mean_colour(const Entry* begin, const Entry* end) {
  double s[3] = {0, 0, 0};
  double n = 0;
  for (const Entry* e = begin; e != end; ++e) {
    for (int c = 0; c < 3; ++c) s[c] += e->mean[c] * static_cast<double>(e->count);
    n += static_cast<double>(e->count);
  }
  auto q = [&](double v) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(v / n), 0L, 255L));
  };
  return Rgb{q(s[0]), q(s[1]), q(s[2])};
}

}  // namespace

Histogram::Histogram() : count_(kBins, 0), sum_r_(kBins, 0), sum_g_(kBins, 0), sum_b_(kBins, 0) {}

void Histogram::add(const std::uint8_t* rgba, std::size_t pixels) {
  for (std::size_t i = 0; i < pixels; ++i) {
    const std::uint8_t* p = rgba + 4 * i;
    const int k = bin_of(p[0], p[1], p[2]);
    ++count_[k];
    sum_r_[k] += p[0];
    sum_g_[k] += p[1];
    sum_b_[k] += p[2];
  }
}

std::vector<Rgb> Histogram::median_cut(int colors) const {
  assert(colors >= 1 && colors <= 256);
  std::vector<Entry> entries;
  for (int k = 0; k < kBins; ++k) {
    if (count_[k] == 0) continue;
    const double n = static_cast<double>(count_[k]);
    entries.push_back({k,
                       count_[k],
                       {static_cast<double>(sum_r_[k]) / n, static_cast<double>(sum_g_[k]) / n,
                        static_cast<double>(sum_b_[k]) / n}});
  }
  if (entries.empty()) return {Rgb{}};
  struct Box {
    std::size_t begin, end;
  };
  std::vector<Box> boxes = {{0, entries.size()}};
  auto range_of = [&](const Box& b, int& channel) {
    double best = -1;
    for (int c = 0; c < 3; ++c) {
      double lo = 1e9, hi = -1e9;
      for (std::size_t i = b.begin; i < b.end; ++i) {
        lo = std::min(lo, entries[i].mean[c]);
        hi = std::max(hi, entries[i].mean[c]);
      }
      if (hi - lo > best) {
        best = hi - lo;
        channel = c;
      }
    }
    return best;
  };
  while (static_cast<int>(boxes.size()) < colors) {
    // Split the box with the largest population x colour range (ties: the first such box).
    int pick = -1, channel = 0;
    double best = 0;
    for (std::size_t b = 0; b < boxes.size(); ++b) {
      if (boxes[b].end - boxes[b].begin < 2) continue;
      int c = 0;
      const double range = range_of(boxes[b], c);
      std::uint64_t n = 0;
      for (std::size_t i = boxes[b].begin; i < boxes[b].end; ++i) n += entries[i].count;
      const double score = range * std::sqrt(static_cast<double>(n)) + 1e-9;
      if (score > best) {
        best = score;
        pick = static_cast<int>(b);
        channel = c;
      }
    }
    if (pick < 0) break;
    Box box = boxes[pick];
    std::sort(entries.begin() + static_cast<std::ptrdiff_t>(box.begin),
              entries.begin() + static_cast<std::ptrdiff_t>(box.end),
              [channel](const Entry& a, const Entry& b) {
                if (a.mean[channel] != b.mean[channel]) return a.mean[channel] < b.mean[channel];
                return a.bin < b.bin;
              });
    std::uint64_t total = 0;
    for (std::size_t i = box.begin; i < box.end; ++i) total += entries[i].count;
    std::uint64_t acc = 0;
    std::size_t split = box.begin + 1;
    for (std::size_t i = box.begin; i + 1 < box.end; ++i) {
      acc += entries[i].count;
      split = i + 1;
      if (2 * acc >= total) break;
    }
    boxes[pick] = {box.begin, split};
    boxes.insert(boxes.begin() + pick + 1, Box{split, box.end});
  }
  std::vector<Rgb> palette;
  palette.reserve(boxes.size());
  for (const Box& b : boxes)
    palette.push_back(mean_colour(entries.data() + b.begin, entries.data() + b.end));
  return palette;
}

std::vector<std::uint8_t> map_to_palette(const std::uint8_t* rgba, int width, int height,
                                         const std::vector<Rgb>& palette, bool dither) {
  assert(!palette.empty() && palette.size() <= 256);
  static constexpr int bayer[4][4] = {{0, 8, 2, 10}, {12, 4, 14, 6}, {3, 11, 1, 9}, {15, 7, 13, 5}};
  // The dither amplitude: about one palette step for a palette spread evenly over the cube.
  const double step = 255.0 / std::max(1.0, std::cbrt(static_cast<double>(palette.size())) - 1);
  // A direct-mapped cache of exact nearest-entry answers (the answer never depends on it).
  constexpr std::size_t kCache = 1 << 16;
  std::vector<std::uint32_t> key(kCache, 0xffffffffu);
  std::vector<std::uint8_t> value(kCache, 0);
  std::vector<std::vector<std::uint8_t>> candidates(kBins);
  std::vector<std::uint8_t> candidates_done(kBins, 0);
  std::vector<std::uint8_t> out(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      const std::uint8_t* p = rgba + 4 * i;
      int r = p[0], g = p[1], b = p[2];
      if (dither) {
        const int d =
            static_cast<int>(std::lround((bayer[y & 3][x & 3] + 0.5) / 16.0 * step - 0.5 * step));
        r = std::clamp(r + d, 0, 255);
        g = std::clamp(g + d, 0, 255);
        b = std::clamp(b + d, 0, 255);
      }
      const std::uint32_t colour = static_cast<std::uint32_t>((r << 16) | (g << 8) | b);
      const std::size_t slot = (colour * 2654435761u) >> 16 & (kCache - 1);
      if (key[slot] != colour) {
        // Only the entries that can be nearest for some colour of this pixel's bin (kept in
        // index order, so ties still go to the lower index).
        const int bin = bin_of(static_cast<std::uint8_t>(r), static_cast<std::uint8_t>(g),
                               static_cast<std::uint8_t>(b));
        if (!candidates_done[bin]) {
          candidates_done[bin] = 1;
          const int lo[3] = {(bin >> 10) << 3, ((bin >> 5) & 31) << 3, (bin & 31) << 3};
          std::vector<int> near(palette.size()), far(palette.size());
          int bound = 1 << 30;
          for (std::size_t k = 0; k < palette.size(); ++k) {
            const int v[3] = {palette[k].r, palette[k].g, palette[k].b};
            near[k] = far[k] = 0;
            for (int c = 0; c < 3; ++c) {
              const int below = lo[c] - v[c], above = v[c] - (lo[c] + 7);
              const int n = std::max({below, above, 0});
              const int f = std::max(std::abs(v[c] - lo[c]), std::abs(v[c] - lo[c] - 7));
              near[k] += n * n;
              far[k] += f * f;
            }
            bound = std::min(bound, far[k]);
          }
          for (std::size_t k = 0; k < palette.size(); ++k)
            if (near[k] <= bound) candidates[bin].push_back(static_cast<std::uint8_t>(k));
        }
        int best = 0;
        int best_d = 1 << 30;
        for (const std::uint8_t k : candidates[bin]) {
          const int dr = r - palette[k].r, dg = g - palette[k].g, db = b - palette[k].b;
          const int dist = dr * dr + dg * dg + db * db;
          if (dist < best_d) {
            best_d = dist;
            best = k;
          }
        }
        key[slot] = colour;
        value[slot] = static_cast<std::uint8_t>(best);
      }
      out[i] = value[slot];
    }
  }
  return out;
}

std::vector<std::uint8_t> lzw_encode(const std::vector<std::uint8_t>& indices, int min_code_size) {
  assert(min_code_size >= 2 && min_code_size <= 8);
  const int clear = 1 << min_code_size;
  const int eoi = clear + 1;
  std::vector<std::uint8_t> out;
  std::uint32_t bits = 0;
  int nbits = 0;
  int code_size = min_code_size + 1;
  auto emit = [&](int code) {
    bits |= static_cast<std::uint32_t>(code) << nbits;
    nbits += code_size;
    while (nbits >= 8) {
      out.push_back(static_cast<std::uint8_t>(bits & 0xff));
      bits >>= 8;
      nbits -= 8;
    }
  };
  // The string table: (prefix code << 8 | byte) -> code, open addressing.
  constexpr int kTable = 1 << 13;
  std::vector<std::int32_t> keys(kTable, -1);
  std::vector<std::uint16_t> codes(kTable, 0);
  int next = eoi + 1;
  auto reset = [&] {
    std::fill(keys.begin(), keys.end(), -1);
    next = eoi + 1;
    code_size = min_code_size + 1;
  };
  emit(clear);
  if (indices.empty()) {
    emit(eoi);
    if (nbits > 0) out.push_back(static_cast<std::uint8_t>(bits & 0xff));
    return out;
  }
  int cur = indices[0];
  for (std::size_t i = 1; i < indices.size(); ++i) {
    const int k = indices[i];
    const std::int32_t key = (cur << 8) | k;
    std::uint32_t h = (static_cast<std::uint32_t>(key) * 2654435761u) >> 19;
    while (keys[h] != -1 && keys[h] != key) h = (h + 1) & (kTable - 1);
    if (keys[h] == key) {
      cur = codes[h];
      continue;
    }
    emit(cur);
    // The decoder widens its codes once its table reaches the current code width.
    if (next >= (1 << code_size) && code_size < 12) ++code_size;
    if (next >= 4095) {
      emit(clear);
      reset();
    } else {
      keys[h] = key;
      codes[h] = static_cast<std::uint16_t>(next++);
    }
    cur = k;
  }
  emit(cur);
  if (next >= (1 << code_size) && code_size < 12) ++code_size;
  emit(eoi);
  if (nbits > 0) out.push_back(static_cast<std::uint8_t>(bits & 0xff));
  return out;
}

}  // namespace gif

namespace {

void put16(std::string& s, int v) {
  s.push_back(static_cast<char>(v & 0xff));
  s.push_back(static_cast<char>((v >> 8) & 0xff));
}

// log2 of the colour table size (1-8) for `n` entries.
int table_bits(std::size_t n) {
  int bits = 1;
  while ((std::size_t{1} << bits) < n) ++bits;
  return bits;
}

void put_palette(std::string& s, const std::vector<gif::Rgb>& palette, int bits) {
  for (std::size_t k = 0; k < (std::size_t{1} << bits); ++k) {
    const gif::Rgb c = k < palette.size() ? palette[k] : gif::Rgb{};
    s.push_back(static_cast<char>(c.r));
    s.push_back(static_cast<char>(c.g));
    s.push_back(static_cast<char>(c.b));
  }
}

}  // namespace

struct GifWriter::Impl {
  std::string path;
  int width = 0, height = 0;
  MovieOptions opt;
  std::ofstream out;
  int frames = 0;
  bool finished = false;
  std::vector<std::vector<std::uint8_t>> kept;  // RGBA frames until finish (global palette)
  gif::Histogram histogram;

  int delay_cs(int f) const {
    const auto at = [&](int i) { return std::lround(100.0 * i / opt.fps); };
    return static_cast<int>(std::clamp(at(f + 1) - at(f), 2L, 65535L));
  }

  void header(const std::vector<gif::Rgb>* global) {
    std::string s = "GIF89a";
    put16(s, width);
    put16(s, height);
    const int bits = global ? table_bits(global->size()) : 1;
    s.push_back(static_cast<char>((global ? 0x80 : 0) | (7 << 4) | (global ? bits - 1 : 0)));
    s.push_back(0);  // background colour index
    s.push_back(0);  // pixel aspect ratio: not given
    if (global) put_palette(s, *global, bits);
    s += "\x21\xff\x0bNETSCAPE2.0\x03\x01";
    put16(s, opt.loop);
    s.push_back(0);
    emit(s);
  }

  void image(const std::uint8_t* rgba, const std::vector<gif::Rgb>& palette, bool local) {
    std::string s = "\x21\xf9\x04";
    s.push_back(static_cast<char>(1 << 2));  // disposal: leave in place; no transparency
    put16(s, delay_cs(frames));
    s.push_back(0);
    s.push_back(0);
    s.push_back(',');
    put16(s, 0);
    put16(s, 0);
    put16(s, width);
    put16(s, height);
    const int bits = table_bits(palette.size());
    s.push_back(static_cast<char>(local ? 0x80 | (bits - 1) : 0));
    if (local) put_palette(s, palette, bits);
    const int min_code = std::max(2, bits);
    s.push_back(static_cast<char>(min_code));
    const std::vector<std::uint8_t> indices =
        gif::map_to_palette(rgba, width, height, palette, opt.dither);
    const std::vector<std::uint8_t> code = gif::lzw_encode(indices, min_code);
    for (std::size_t i = 0; i < code.size(); i += 255) {
      const std::size_t n = std::min<std::size_t>(255, code.size() - i);
      s.push_back(static_cast<char>(n));
      s.append(reinterpret_cast<const char*>(code.data() + i), n);
    }
    s.push_back(0);
    emit(s);
    ++frames;
  }

  void emit(const std::string& s) {
    out.write(s.data(), static_cast<std::streamsize>(s.size()));
    if (!out) throw file_error(path, "cannot write");
  }
};

GifWriter::GifWriter(const std::string& path, int width, int height, const MovieOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.width = width;
  m.height = height;
  m.opt = options;
  check_common(path, width, height, options);
  if (width > 65535 || height > 65535) throw file_error(path, "GIF frames are at most 65535 px");
  if (options.colors < 2 || options.colors > 256)
    throw file_error(path, "GIF colours " + std::to_string(options.colors) + " outside 2-256");
  if (options.loop < 0 || options.loop > 65535)
    throw file_error(path, "GIF loop count " + std::to_string(options.loop) + " outside 0-65535");
  m.out.open(path, std::ios::binary | std::ios::trunc);
  if (!m.out) throw file_error(path, "cannot open for writing");
  if (options.palette == GifPalette::PerFrame) m.header(nullptr);
}

GifWriter::~GifWriter() {
  try {
    finish();
  } catch (const std::exception&) {
    // finish() reports errors to callers that ask; a destructor cannot.
  }
}

void GifWriter::write(const std::uint8_t* rgba, int width, int height) {
  Impl& m = *impl_;
  if (m.finished) throw file_error(m.path, "write after finish");
  check_frame_size(m.path, m.width, m.height, width, height);
  assert(rgba != nullptr);
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  if (m.opt.palette == GifPalette::Global) {
    m.histogram.add(rgba, pixels);
    m.kept.emplace_back(rgba, rgba + 4 * pixels);
    ++m.frames;
    return;
  }
  gif::Histogram h;
  h.add(rgba, pixels);
  m.image(rgba, h.median_cut(m.opt.colors), true);
}

void GifWriter::finish() {
  Impl& m = *impl_;
  if (m.finished) return;
  m.finished = true;
  if (m.frames == 0) {
    m.out.close();
    throw file_error(m.path, "no frames were written");
  }
  if (m.opt.palette == GifPalette::Global) {
    const std::vector<gif::Rgb> palette = m.histogram.median_cut(m.opt.colors);
    m.header(&palette);
    m.frames = 0;
    for (auto& f : m.kept) {
      m.image(f.data(), palette, false);
      std::vector<std::uint8_t>().swap(f);
    }
    m.kept.clear();
  }
  m.emit(";");
  m.out.close();
  if (!m.out) throw file_error(m.path, "cannot write");
}

const std::string& GifWriter::path() const { return impl_->path; }
int GifWriter::frames() const { return impl_->frames; }

// ---------------------------------------------------------------------------------------------

std::unique_ptr<FrameWriter> open_movie(const std::string& path, int width, int height,
                                        const MovieOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext == ".gif") return std::make_unique<GifWriter>(path, width, height, options);
  if (ext == ".mp4" || ext == ".m4v" || ext == ".mov")
    return std::make_unique<VideoWriter>(path, width, height, options);
  throw file_error(path, "unknown movie type '" + ext + "': use .mp4 or .gif");
}

MovieSet::MovieSet(const std::vector<std::string>& paths, int width, int height,
                   const MovieOptions& options) {
  for (const std::string& p : paths) writers_.push_back(open_movie(p, width, height, options));
}

void MovieSet::write(const std::uint8_t* rgba, int width, int height) {
  for (auto& w : writers_) w->write(rgba, width, height);
}

void MovieSet::write(const Image& image) { write(image.bytes(), image.width(), image.height()); }

void MovieSet::finish() {
  std::string first;
  for (auto& w : writers_) {
    try {
      w->finish();
    } catch (const Error& e) {
      if (first.empty()) first = e.what();
    }
  }
  if (!first.empty()) throw Error(first);
}

int MovieSet::frames() const { return writers_.empty() ? 0 : writers_.front()->frames(); }

}  // namespace sabiom
