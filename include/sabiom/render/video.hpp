// Movies from RGBA frames: MP4 (H.264 with libx264, else MPEG-4 part 2, through libav) and
// animated GIF (an own encoder: median-cut palette, LZW, NETSCAPE2.0 loop). A frame is `width` x
// `height` pixels of tightly packed RGBA8 rows, the top row first (4 * width bytes a row); alpha
// is ignored (frames are taken as opaque). Output is deterministic: the same frames and options
// give the same bytes (for MP4: with the same libav and x264 versions).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace sabiom {

class Image;  // sabiom/render/image.hpp

enum class VideoCodec {
  Auto,   // H.264 (libx264) when libav has it, else MPEG-4 part 2
  H264,   // libx264; a sabiom::Error when libav lacks it
  Mpeg4,  // libav's native MPEG-4 part 2 encoder
};
[[nodiscard]] const char* to_string(VideoCodec codec);  // "auto", "h264", "mpeg4"
// Parses "auto", "h264" (or "x264", "libx264") or "mpeg4"; throws sabiom::Error otherwise.
[[nodiscard]] VideoCodec parse_video_codec(const std::string& text);

enum class GifPalette {
  Global,    // one palette from all frames (the frames are kept until finish())
  PerFrame,  // a local palette per frame (frames are written as they come)
};

// Options of both writers; each uses the fields that concern it.
struct MovieOptions {
  double fps = 30;  // frames per second [1/s], > 0 (any value: 29.97 is kept as 2997/100)
  // MP4
  VideoCodec codec = VideoCodec::Auto;
  int crf = 20;  // H.264 constant rate factor 0-51 (0 lossless, 18 visually lossless, 23 the
                 // x264 default); MPEG-4 uses the fixed quantiser clamp(round(crf / 4), 2, 31)
  std::string preset = "medium";  // x264 preset (ultrafast ... veryslow)
  bool faststart = true;          // moov atom before the data, so browsers can play while loading
  // GIF
  GifPalette palette = GifPalette::Global;
  int colors = 256;     // palette entries at most, 2-256
  bool dither = false;  // 4x4 ordered (Bayer) dithering against the palette
  int loop = 0;         // NETSCAPE2.0 loop count: 0 forever, n: n repeats
};

// Common interface of the movie writers: write() frames, then finish(). The destructor finishes a
// writer that was not finished, swallowing errors; call finish() to see them.
class FrameWriter {
 public:
  virtual ~FrameWriter() = default;
  // Appends a frame of the writer's size (throws sabiom::Error on another size).
  virtual void write(const std::uint8_t* rgba, int width, int height) = 0;
  void write(const Image& image);
  // Writes everything that is pending and closes the file; later calls do nothing.
  virtual void finish() = 0;
  [[nodiscard]] virtual const std::string& path() const = 0;
  [[nodiscard]] virtual int frames() const = 0;  // frames written so far
};

// MP4 through libav: yuv420p (BT.601, limited range); odd widths or heights are padded to even
// by repeating the last column or row. The file is created by the constructor.
class VideoWriter final : public FrameWriter {
 public:
  // Throws sabiom::Error naming `path` when the file cannot be opened, the encoder is missing or
  // an option is out of range.
  VideoWriter(const std::string& path, int width, int height, const MovieOptions& options = {});
  ~VideoWriter() override;
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  using FrameWriter::write;
  void write(const std::uint8_t* rgba, int width, int height) override;
  void finish() override;
  [[nodiscard]] const std::string& path() const override;
  [[nodiscard]] int frames() const override;
  [[nodiscard]] const std::string& encoder() const;  // "libx264" or "mpeg4"
  [[nodiscard]] int coded_width() const;             // width rounded up to even
  [[nodiscard]] int coded_height() const;            // height rounded up to even

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// True when libav has the libx264 encoder (VideoCodec::Auto then gives H.264).
[[nodiscard]] bool h264_available();

// Animated GIF89a: palette by median cut over the frames' colours (5 bits a channel), nearest
// palette entry per pixel, LZW, NETSCAPE2.0 loop extension. Frame delays are whole centiseconds
// with the rounding carried over (30 fps: 3, 4, 3, 3, 4, 3, ...), at least 2 (browsers slow
// shorter delays down to 10). The file is created by the constructor.
class GifWriter final : public FrameWriter {
 public:
  GifWriter(const std::string& path, int width, int height, const MovieOptions& options = {});
  ~GifWriter() override;
  GifWriter(const GifWriter&) = delete;
  GifWriter& operator=(const GifWriter&) = delete;

  using FrameWriter::write;
  void write(const std::uint8_t* rgba, int width, int height) override;
  void finish() override;
  [[nodiscard]] const std::string& path() const override;
  [[nodiscard]] int frames() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A writer chosen by the file's extension: .gif gives a GifWriter, .mp4, .m4v and .mov a
// VideoWriter; anything else is a sabiom::Error naming the file.
[[nodiscard]] std::unique_ptr<FrameWriter> open_movie(const std::string& path, int width,
                                                      int height, const MovieOptions& options = {});

// The same frames to several files at once (e.g. out/joy.mp4 and out/joy.gif).
class MovieSet {
 public:
  MovieSet(const std::vector<std::string>& paths, int width, int height,
           const MovieOptions& options = {});
  void write(const std::uint8_t* rgba, int width, int height);
  void write(const Image& image);
  void finish();  // finishes every writer; throws the first error after trying them all
  [[nodiscard]] int frames() const;
  [[nodiscard]] const std::vector<std::unique_ptr<FrameWriter>>& writers() const {
    return writers_;
  }

 private:
  std::vector<std::unique_ptr<FrameWriter>> writers_;
};

// The GIF building blocks, public for tests and other users.
namespace gif {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

// Accumulates colour counts (5 bits a channel, with the exact mean colour of each bin).
class Histogram {
 public:
  Histogram();
  void add(const std::uint8_t* rgba, std::size_t pixels);
  // At most `colors` entries by median cut: deterministic; a bin is never split, so frames with
  // at most `colors` distinct bins get their mean colours exactly.
  [[nodiscard]] std::vector<Rgb> median_cut(int colors) const;

 private:
  std::vector<std::uint64_t> count_, sum_r_, sum_g_, sum_b_;
};

// Maps RGBA pixels to indices of the nearest palette entry (squared RGB distance, ties to the
// lower index), optionally with 4x4 ordered dithering.
[[nodiscard]] std::vector<std::uint8_t> map_to_palette(const std::uint8_t* rgba, int width,
                                                       int height, const std::vector<Rgb>& palette,
                                                       bool dither);

// The GIF LZW code stream (before packing into sub-blocks) of `indices` with the given minimum
// code size (2-8), as packed bytes, least significant bit first.
[[nodiscard]] std::vector<std::uint8_t> lzw_encode(const std::vector<std::uint8_t>& indices,
                                                   int min_code_size);

}  // namespace gif

}  // namespace sabiom
