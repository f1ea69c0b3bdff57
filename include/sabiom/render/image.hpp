// RGBA8 images: PNG files (libpng), crops, compositions (side by side, stacked, grids) and a small
// built-in bitmap font for labels. Pixels are row-major, top row first, not premultiplied.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace sabiom {

struct Rgba {
  std::uint8_t r = 0, g = 0, b = 0, a = 255;
  friend bool operator==(const Rgba&, const Rgba&) = default;
};

class Image {
 public:
  Image() = default;
  // A width x height image filled with `fill`. Throws sabiom::Error for a negative size or one
  // over 32768 pixels a side.
  Image(int width, int height, Rgba fill = {0, 0, 0, 0});

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] bool empty() const { return width_ == 0 || height_ == 0; }
  [[nodiscard]] bool contains(int x, int y) const {
    return x >= 0 && y >= 0 && x < width_ && y < height_;
  }
  // Pixel (x, y): x to the right, y down; asserts that it lies inside.
  [[nodiscard]] Rgba& at(int x, int y);
  [[nodiscard]] const Rgba& at(int x, int y) const;
  [[nodiscard]] Rgba* row(int y) { return pixels_.data() + static_cast<std::size_t>(y) * width_; }
  [[nodiscard]] const Rgba* row(int y) const {
    return pixels_.data() + static_cast<std::size_t>(y) * width_;
  }
  [[nodiscard]] std::vector<Rgba>& pixels() { return pixels_; }
  [[nodiscard]] const std::vector<Rgba>& pixels() const { return pixels_; }
  // The bytes R, G, B, A, R, ... (width x height x 4).
  [[nodiscard]] std::uint8_t* bytes();
  [[nodiscard]] const std::uint8_t* bytes() const;
  void fill(Rgba colour);
  // Flips the rows (OpenGL reads pixels bottom row first).
  void flip_vertically();

  friend bool operator==(const Image& a, const Image& b) {
    return a.width_ == b.width_ && a.height_ == b.height_ && a.pixels_ == b.pixels_;
  }

 private:
  int width_ = 0, height_ = 0;
  std::vector<Rgba> pixels_;
};

// PNG files (8-bit RGBA). Errors (cannot open, not a PNG, truncated, ...) throw sabiom::Error
// naming the file. read_png converts any PNG (grey, palette, 16-bit) to RGBA8.
void write_png(const std::string& path, const Image& image);
[[nodiscard]] Image read_png(const std::string& path);
// The same in memory (for example to embed images in an HTML page as data: URIs).
[[nodiscard]] std::vector<std::uint8_t> encode_png(const Image& image);
[[nodiscard]] Image decode_png(const std::vector<std::uint8_t>& bytes,
                               const std::string& what = "PNG data");

// The part of `image` in the rectangle (x, y, width, height), clipped to the image (possibly
// empty).
[[nodiscard]] Image crop(const Image& image, int x, int y, int width, int height);
// Draws `src` over `dst` with its top-left corner at (x, y), blending by src's alpha; the parts
// outside dst are dropped.
void blit(Image& dst, const Image& src, int x, int y);
// Fills the rectangle, blending by the colour's alpha.
void fill_rect(Image& image, int x, int y, int width, int height, Rgba colour);
// `image` with `margin` pixels of `background` on every side.
[[nodiscard]] Image pad(const Image& image, int margin, Rgba background);
// Resamples to width x height (bilinear, with box filtering when shrinking).
[[nodiscard]] Image resize(const Image& image, int width, int height);

// Compositions: images side by side (left to right), stacked (top to bottom) or in a grid of
// `columns` columns (row by row), `margin` pixels of `background` around and between them. Images
// of different sizes are centred in their cells (cells as large as the largest image in their
// column / row).
[[nodiscard]] Image hstack(const std::vector<Image>& images, int margin = 0,
                           Rgba background = {255, 255, 255, 255});
[[nodiscard]] Image vstack(const std::vector<Image>& images, int margin = 0,
                           Rgba background = {255, 255, 255, 255});
[[nodiscard]] Image grid(const std::vector<Image>& images, int columns, int margin = 0,
                         Rgba background = {255, 255, 255, 255});

// The built-in 5x7 bitmap font (cell 6 x 10 pixels at scale 1, with descenders): digits, A-Z,
// a-z and . , : ; - + = / \ ( ) [ ] % _ ' " ! ? * < > | # ~ and space; other characters are drawn
// as a box. `scale` is an integer pixel magnification (>= 1).
struct TextSize {
  int width = 0, height = 0;
};
[[nodiscard]] TextSize text_size(const std::string& text, int scale = 1);
// Draws `text` with its top-left corner at (x, y), blending by the colour's alpha; newlines start
// new lines.
void draw_text(Image& image, int x, int y, const std::string& text, Rgba colour, int scale = 1);
// `image` with a strip above holding `title` centred (text scale `scale`).
[[nodiscard]] Image titled(const Image& image, const std::string& title, int scale = 2,
                           Rgba text = {40, 40, 40, 255}, Rgba background = {255, 255, 255, 255});

}  // namespace sabiom
