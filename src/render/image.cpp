// RGBA8 images, PNG via libpng's simplified API, compositions and the built-in bitmap font.
#include <png.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <sabiom/core/error.hpp>
#include <sabiom/render/image.hpp>
#include <string>
#include <vector>

namespace sabiom {

static_assert(sizeof(Rgba) == 4, "Rgba must be 4 packed bytes");

namespace {

constexpr int kMaxSide = 32768;

std::uint8_t blend_channel(std::uint8_t dst, std::uint8_t src, int alpha) {
  return static_cast<std::uint8_t>((src * alpha + dst * (255 - alpha) + 127) / 255);
}

// "over" compositing of a non-premultiplied source onto a non-premultiplied destination.
void blend(Rgba& dst, Rgba src) {
  if (src.a == 255) {
    dst = src;
    return;
  }
  if (src.a == 0) return;
  if (dst.a == 255) {
    dst.r = blend_channel(dst.r, src.r, src.a);
    dst.g = blend_channel(dst.g, src.g, src.a);
    dst.b = blend_channel(dst.b, src.b, src.a);
    return;
  }
  const double sa = src.a / 255.0, da = dst.a / 255.0;
  const double oa = sa + da * (1 - sa);
  auto ch = [&](std::uint8_t s, std::uint8_t d) {
    return static_cast<std::uint8_t>(std::lround((s * sa + d * da * (1 - sa)) / oa));
  };
  dst = {ch(src.r, dst.r), ch(src.g, dst.g), ch(src.b, dst.b),
         static_cast<std::uint8_t>(std::lround(oa * 255))};
}

std::string png_message(const png_image& img) {
  return img.message[0] != '\0' ? std::string(img.message) : std::string("libpng error");
}

}  // namespace

Image::Image(int width, int height, Rgba fill) {
  if (width < 0 || height < 0 || width > kMaxSide || height > kMaxSide) {
    throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is invalid (each side must lie in [0, " + std::to_string(kMaxSide) + "])");
  }
  width_ = width;
  height_ = height;
  pixels_.assign(static_cast<std::size_t>(width) * height, fill);
}

Rgba& Image::at(int x, int y) {
  assert(contains(x, y));
  return pixels_[static_cast<std::size_t>(y) * width_ + x];
}

const Rgba& Image::at(int x, int y) const {
  assert(contains(x, y));
  return pixels_[static_cast<std::size_t>(y) * width_ + x];
}

std::uint8_t* Image::bytes() { return reinterpret_cast<std::uint8_t*>(pixels_.data()); }
const std::uint8_t* Image::bytes() const {
  return reinterpret_cast<const std::uint8_t*>(pixels_.data());
}

void Image::fill(Rgba colour) { std::fill(pixels_.begin(), pixels_.end(), colour); }

void Image::flip_vertically() {
  for (int y = 0; y < height_ / 2; ++y)
    std::swap_ranges(row(y), row(y) + width_, row(height_ - 1 - y));
}

// ---------------------------------------------------------------------------------------------
// PNG

namespace {

png_image png_header(const Image& image) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(image.width());
  img.height = static_cast<png_uint_32>(image.height());
  img.format = PNG_FORMAT_RGBA;
  return img;
}

}  // namespace

void write_png(const std::string& path, const Image& image) {
  if (image.empty()) throw file_error(path, "cannot write an empty image as PNG");
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr)
    throw file_error(path, std::string("cannot open for writing: ") + std::strerror(errno));
  png_image img = png_header(image);
  const int ok = png_image_write_to_stdio(&img, f, 0, image.bytes(), 0, nullptr);
  const std::string msg = ok ? "" : png_message(img);
  png_image_free(&img);
  const bool flushed = std::fflush(f) == 0 && !std::ferror(f);
  const int err = errno;
  const bool closed = std::fclose(f) == 0;
  if (!ok) throw file_error(path, "cannot write PNG: " + msg);
  if (!flushed || !closed)
    throw file_error(path, std::string("cannot write PNG: ") + std::strerror(err));
}

std::vector<std::uint8_t> encode_png(const Image& image) {
  if (image.empty()) throw Error("cannot encode an empty image as PNG");
  png_image img = png_header(image);
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&img, nullptr, &size, 0, image.bytes(), 0, nullptr)) {
    const std::string msg = png_message(img);
    png_image_free(&img);
    throw Error("cannot encode PNG: " + msg);
  }
  std::vector<std::uint8_t> out(size);
  if (!png_image_write_to_memory(&img, out.data(), &size, 0, image.bytes(), 0, nullptr)) {
    const std::string msg = png_message(img);
    png_image_free(&img);
    throw Error("cannot encode PNG: " + msg);
  }
  out.resize(size);
  return out;
}

namespace {

// Throws file_error(what, ...) for a chunk that runs past the end of the data: libpng allocates
// a chunk's announced length before it reads it, so a tiny file could claim gigabytes. Data that
// does not start with the PNG signature is left to libpng's message.
void check_png_chunks(const std::vector<std::uint8_t>& b, const std::string& what) {
  static constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() < 8 || !std::equal(kSignature, kSignature + 8, b.begin())) return;
  std::size_t at = 8;
  while (at + 8 <= b.size()) {
    const std::uint64_t length = (std::uint64_t{b[at]} << 24) | (std::uint64_t{b[at + 1]} << 16) |
                                 (std::uint64_t{b[at + 2]} << 8) | b[at + 3];
    std::string type(4, '?');
    for (int k = 0; k < 4; ++k) {
      const std::uint8_t c = b[at + 4 + static_cast<std::size_t>(k)];
      if (std::isalpha(c)) type[static_cast<std::size_t>(k)] = static_cast<char>(c);
    }
    if (at + 12 + length > b.size()) {
      throw file_error(what, "PNG chunk '" + type + "' at byte " + std::to_string(at) + " is " +
                                 std::to_string(length) +
                                 " bytes long, past the end of the data (" +
                                 std::to_string(b.size()) + " bytes)");
    }
    if (type == "IEND") return;
    at += 12 + static_cast<std::size_t>(length);
  }
}

// Finishes a read begun on `img` (header known); throws file_error(what, ...) on failure.
Image finish_png_read(png_image& img, const std::string& what) {
  img.format = PNG_FORMAT_RGBA;
  if (img.width == 0 || img.height == 0 || img.width > static_cast<png_uint_32>(kMaxSide) ||
      img.height > static_cast<png_uint_32>(kMaxSide)) {
    const std::string size = std::to_string(img.width) + "x" + std::to_string(img.height);
    png_image_free(&img);
    throw file_error(what, "PNG of unsupported size " + size);
  }
  Image out(static_cast<int>(img.width), static_cast<int>(img.height));
  if (!png_image_finish_read(&img, nullptr, out.bytes(), 0, nullptr)) {
    const std::string msg = png_message(img);
    png_image_free(&img);
    throw file_error(what, "not a valid PNG: " + msg);
  }
  png_image_free(&img);
  return out;
}

}  // namespace

Image read_png(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw file_error(path, std::string("cannot open: ") + std::strerror(errno));
  // The whole file, so that decode_png checks its chunks against its size.
  std::vector<std::uint8_t> bytes;
  std::uint8_t chunk[1 << 16];
  std::size_t n = 0;
  while ((n = std::fread(chunk, 1, sizeof chunk, f)) > 0)
    bytes.insert(bytes.end(), chunk, chunk + n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw file_error(path, std::string("cannot read: ") + std::strerror(errno));
  return decode_png(bytes, path);
}

Image decode_png(const std::vector<std::uint8_t>& bytes, const std::string& what) {
  check_png_chunks(bytes, what);
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&img, bytes.data(), bytes.size())) {
    const std::string msg = png_message(img);
    png_image_free(&img);
    throw file_error(what, "not a valid PNG: " + msg);
  }
  return finish_png_read(img, what);
}

// ---------------------------------------------------------------------------------------------
// Crops and compositions

Image crop(const Image& image, int x, int y, int width, int height) {
  const int x0 = std::clamp(x, 0, image.width()), y0 = std::clamp(y, 0, image.height());
  const int x1 = std::clamp(x + std::max(width, 0), 0, image.width());
  const int y1 = std::clamp(y + std::max(height, 0), 0, image.height());
  Image out(x1 - x0, y1 - y0);
  for (int r = y0; r < y1; ++r) std::copy(image.row(r) + x0, image.row(r) + x1, out.row(r - y0));
  return out;
}

void blit(Image& dst, const Image& src, int x, int y) {
  const int x0 = std::max(0, x), y0 = std::max(0, y);
  const int x1 = std::min(dst.width(), x + src.width()),
            y1 = std::min(dst.height(), y + src.height());
  for (int r = y0; r < y1; ++r) {
    const Rgba* s = src.row(r - y) + (x0 - x);
    Rgba* d = dst.row(r) + x0;
    for (int c = x0; c < x1; ++c) blend(*d++, *s++);
  }
}

void fill_rect(Image& image, int x, int y, int width, int height, Rgba colour) {
  const int x0 = std::max(0, x), y0 = std::max(0, y);
  const int x1 = std::min(image.width(), x + width), y1 = std::min(image.height(), y + height);
  for (int r = y0; r < y1; ++r) {
    Rgba* d = image.row(r);
    for (int c = x0; c < x1; ++c) blend(d[c], colour);
  }
}

Image pad(const Image& image, int margin, Rgba background) {
  margin = std::max(margin, 0);
  Image out(image.width() + 2 * margin, image.height() + 2 * margin, background);
  blit(out, image, margin, margin);
  return out;
}

namespace {

// Halves each side (2x2 box filter), rounding odd sides up.
Image halve(const Image& in) {
  Image out((in.width() + 1) / 2, (in.height() + 1) / 2);
  for (int y = 0; y < out.height(); ++y) {
    for (int x = 0; x < out.width(); ++x) {
      int sum[4] = {0, 0, 0, 0}, n = 0;
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          const int sx = std::min(2 * x + dx, in.width() - 1);
          const int sy = std::min(2 * y + dy, in.height() - 1);
          const Rgba p = in.at(sx, sy);
          sum[0] += p.r * p.a;
          sum[1] += p.g * p.a;
          sum[2] += p.b * p.a;
          sum[3] += p.a;
          ++n;
        }
      }
      Rgba& o = out.at(x, y);
      o.a = static_cast<std::uint8_t>((sum[3] + n / 2) / n);
      if (sum[3] > 0) {
        o.r = static_cast<std::uint8_t>((sum[0] + sum[3] / 2) / sum[3]);
        o.g = static_cast<std::uint8_t>((sum[1] + sum[3] / 2) / sum[3]);
        o.b = static_cast<std::uint8_t>((sum[2] + sum[3] / 2) / sum[3]);
      } else {
        o.r = o.g = o.b = 0;
      }
    }
  }
  return out;
}

}  // namespace

Image resize(const Image& image, int width, int height) {
  Image out(width, height);
  if (out.empty() || image.empty()) return out;
  Image src = image;
  while (src.width() >= 2 * width && src.height() >= 2 * height && src.width() > 1 &&
         src.height() > 1) {
    src = halve(src);
  }
  const double sx = static_cast<double>(src.width()) / width;
  const double sy = static_cast<double>(src.height()) / height;
  for (int y = 0; y < height; ++y) {
    const double fy = std::clamp((y + 0.5) * sy - 0.5, 0.0, src.height() - 1.0);
    const int y0 = static_cast<int>(fy), y1 = std::min(y0 + 1, src.height() - 1);
    const double ty = fy - y0;
    for (int x = 0; x < width; ++x) {
      const double fx = std::clamp((x + 0.5) * sx - 0.5, 0.0, src.width() - 1.0);
      const int x0 = static_cast<int>(fx), x1 = std::min(x0 + 1, src.width() - 1);
      const double tx = fx - x0;
      const Rgba* p[4] = {&src.at(x0, y0), &src.at(x1, y0), &src.at(x0, y1), &src.at(x1, y1)};
      const double w[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
      double acc[4] = {0, 0, 0, 0};
      for (int k = 0; k < 4; ++k) {
        const double a = w[k] * p[k]->a;
        acc[0] += a * p[k]->r;
        acc[1] += a * p[k]->g;
        acc[2] += a * p[k]->b;
        acc[3] += a;
      }
      Rgba& o = out.at(x, y);
      o.a = static_cast<std::uint8_t>(std::lround(acc[3]));
      if (acc[3] > 0) {
        o.r = static_cast<std::uint8_t>(std::lround(acc[0] / acc[3]));
        o.g = static_cast<std::uint8_t>(std::lround(acc[1] / acc[3]));
        o.b = static_cast<std::uint8_t>(std::lround(acc[2] / acc[3]));
      } else {
        o.r = o.g = o.b = 0;
      }
    }
  }
  return out;
}

Image grid(const std::vector<Image>& images, int columns, int margin, Rgba background) {
  margin = std::max(margin, 0);
  if (images.empty()) return Image(2 * margin, 2 * margin, background);
  columns = std::clamp(columns, 1, static_cast<int>(images.size()));
  const int n = static_cast<int>(images.size());
  const int rows = (n + columns - 1) / columns;
  std::vector<int> col_w(columns, 0), row_h(rows, 0);
  for (int i = 0; i < n; ++i) {
    col_w[i % columns] = std::max(col_w[i % columns], images[i].width());
    row_h[i / columns] = std::max(row_h[i / columns], images[i].height());
  }
  std::vector<int> col_x(columns), row_y(rows);
  int w = margin, h = margin;
  for (int c = 0; c < columns; ++c) {
    col_x[c] = w;
    w += col_w[c] + margin;
  }
  for (int r = 0; r < rows; ++r) {
    row_y[r] = h;
    h += row_h[r] + margin;
  }
  Image out(w, h, background);
  for (int i = 0; i < n; ++i) {
    const int c = i % columns, r = i / columns;
    blit(out, images[i], col_x[c] + (col_w[c] - images[i].width()) / 2,
         row_y[r] + (row_h[r] - images[i].height()) / 2);
  }
  return out;
}

Image hstack(const std::vector<Image>& images, int margin, Rgba background) {
  return grid(images, std::max<int>(1, static_cast<int>(images.size())), margin, background);
}

Image vstack(const std::vector<Image>& images, int margin, Rgba background) {
  return grid(images, 1, margin, background);
}

// ---------------------------------------------------------------------------------------------
// Bitmap font: 5 columns x 9 rows per glyph (rows 0-6 above the baseline, 7-8 descenders), bit 4
// the leftmost column.

namespace {

constexpr int kGlyphW = 5, kGlyphH = 9, kAdvance = 6, kLineHeight = 10;

struct Glyph {
  char c;
  std::array<std::uint8_t, kGlyphH> rows;
};

constexpr Glyph kGlyphs[] = {
    {'0', {0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e, 0x00, 0x00}},
    {'1', {0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00, 0x00}},
    {'2', {0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f, 0x00, 0x00}},
    {'3', {0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e, 0x00, 0x00}},
    {'4', {0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02, 0x00, 0x00}},
    {'5', {0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e, 0x00, 0x00}},
    {'6', {0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e, 0x00, 0x00}},
    {'7', {0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08, 0x00, 0x00}},
    {'8', {0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e, 0x00, 0x00}},
    {'9', {0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c, 0x00, 0x00}},
    {'A', {0x0e, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11, 0x00, 0x00}},
    {'B', {0x1e, 0x11, 0x11, 0x1e, 0x11, 0x11, 0x1e, 0x00, 0x00}},
    {'C', {0x0e, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0e, 0x00, 0x00}},
    {'D', {0x1c, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1c, 0x00, 0x00}},
    {'E', {0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x1f, 0x00, 0x00}},
    {'F', {0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x10, 0x00, 0x00}},
    {'G', {0x0e, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0f, 0x00, 0x00}},
    {'H', {0x11, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11, 0x00, 0x00}},
    {'I', {0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00, 0x00}},
    {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0c, 0x00, 0x00}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11, 0x00, 0x00}},
    {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1f, 0x00, 0x00}},
    {'M', {0x11, 0x1b, 0x15, 0x15, 0x11, 0x11, 0x11, 0x00, 0x00}},
    {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11, 0x00, 0x00}},
    {'O', {0x0e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e, 0x00, 0x00}},
    {'P', {0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10, 0x10, 0x00, 0x00}},
    {'Q', {0x0e, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0d, 0x00, 0x00}},
    {'R', {0x1e, 0x11, 0x11, 0x1e, 0x14, 0x12, 0x11, 0x00, 0x00}},
    {'S', {0x0f, 0x10, 0x10, 0x0e, 0x01, 0x01, 0x1e, 0x00, 0x00}},
    {'T', {0x1f, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x00}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e, 0x00, 0x00}},
    {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0a, 0x04, 0x00, 0x00}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0a, 0x00, 0x00}},
    {'X', {0x11, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x11, 0x00, 0x00}},
    {'Y', {0x11, 0x11, 0x0a, 0x04, 0x04, 0x04, 0x04, 0x00, 0x00}},
    {'Z', {0x1f, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1f, 0x00, 0x00}},
    {'a', {0x00, 0x00, 0x0e, 0x01, 0x0f, 0x11, 0x0f, 0x00, 0x00}},
    {'b', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1e, 0x00, 0x00}},
    {'c', {0x00, 0x00, 0x0e, 0x10, 0x10, 0x11, 0x0e, 0x00, 0x00}},
    {'d', {0x01, 0x01, 0x0d, 0x13, 0x11, 0x11, 0x0f, 0x00, 0x00}},
    {'e', {0x00, 0x00, 0x0e, 0x11, 0x1f, 0x10, 0x0e, 0x00, 0x00}},
    {'f', {0x06, 0x09, 0x08, 0x1c, 0x08, 0x08, 0x08, 0x00, 0x00}},
    {'g', {0x00, 0x00, 0x0f, 0x11, 0x11, 0x11, 0x0f, 0x01, 0x0e}},
    {'h', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00}},
    {'i', {0x04, 0x00, 0x0c, 0x04, 0x04, 0x04, 0x0e, 0x00, 0x00}},
    {'j', {0x02, 0x00, 0x06, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0c}},
    {'k', {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12, 0x00, 0x00}},
    {'l', {0x0c, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00, 0x00}},
    {'m', {0x00, 0x00, 0x1a, 0x15, 0x15, 0x15, 0x15, 0x00, 0x00}},
    {'n', {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00}},
    {'o', {0x00, 0x00, 0x0e, 0x11, 0x11, 0x11, 0x0e, 0x00, 0x00}},
    {'p', {0x00, 0x00, 0x1e, 0x11, 0x11, 0x11, 0x1e, 0x10, 0x10}},
    {'q', {0x00, 0x00, 0x0f, 0x11, 0x11, 0x11, 0x0f, 0x01, 0x01}},
    {'r', {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10, 0x00, 0x00}},
    {'s', {0x00, 0x00, 0x0f, 0x10, 0x0e, 0x01, 0x1e, 0x00, 0x00}},
    {'t', {0x08, 0x08, 0x1c, 0x08, 0x08, 0x09, 0x06, 0x00, 0x00}},
    {'u', {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0d, 0x00, 0x00}},
    {'v', {0x00, 0x00, 0x11, 0x11, 0x11, 0x0a, 0x04, 0x00, 0x00}},
    {'w', {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0a, 0x00, 0x00}},
    {'x', {0x00, 0x00, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x00, 0x00}},
    {'y', {0x00, 0x00, 0x11, 0x11, 0x11, 0x11, 0x0f, 0x01, 0x0e}},
    {'z', {0x00, 0x00, 0x1f, 0x02, 0x04, 0x08, 0x1f, 0x00, 0x00}},
    {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c, 0x00, 0x00}},
    {',', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x04, 0x08, 0x00}},
    {':', {0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x0c, 0x00, 0x00, 0x00}},
    {';', {0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x04, 0x08, 0x00, 0x00}},
    {'-', {0x00, 0x00, 0x00, 0x0e, 0x00, 0x00, 0x00, 0x00, 0x00}},
    {'+', {0x00, 0x04, 0x04, 0x1f, 0x04, 0x04, 0x00, 0x00, 0x00}},
    {'=', {0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00, 0x00, 0x00}},
    {'/', {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00, 0x00, 0x00}},
    {'\\', {0x00, 0x10, 0x08, 0x04, 0x02, 0x01, 0x00, 0x00, 0x00}},
    {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02, 0x00, 0x00}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08, 0x00, 0x00}},
    {'[', {0x0e, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0e, 0x00, 0x00}},
    {']', {0x0e, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0e, 0x00, 0x00}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03, 0x00, 0x00}},
    {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1f, 0x00, 0x00}},
    {'\'', {0x04, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}},
    {'"', {0x0a, 0x0a, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}},
    {'!', {0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04, 0x00, 0x00}},
    {'?', {0x0e, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04, 0x00, 0x00}},
    {'*', {0x00, 0x04, 0x15, 0x0e, 0x15, 0x04, 0x00, 0x00, 0x00}},
    {'<', {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02, 0x00, 0x00}},
    {'>', {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08, 0x00, 0x00}},
    {'|', {0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x00}},
    {'#', {0x0a, 0x0a, 0x1f, 0x0a, 0x1f, 0x0a, 0x0a, 0x00, 0x00}},
    {'~', {0x00, 0x00, 0x08, 0x15, 0x02, 0x00, 0x00, 0x00, 0x00}},
};

constexpr std::array<std::uint8_t, kGlyphH> kBox = {0x1f, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1f, 0, 0};
constexpr std::array<std::uint8_t, kGlyphH> kSpace = {};

const std::array<std::uint8_t, kGlyphH>& glyph(char c) {
  static const auto table = [] {
    std::array<const std::array<std::uint8_t, kGlyphH>*, 128> t{};
    for (const Glyph& g : kGlyphs) t[static_cast<unsigned char>(g.c)] = &g.rows;
    return t;
  }();
  if (c == ' ') return kSpace;
  const auto u = static_cast<unsigned char>(c);
  if (u < 128 && table[u] != nullptr) return *table[u];
  return kBox;
}

}  // namespace

TextSize text_size(const std::string& text, int scale) {
  scale = std::max(scale, 1);
  if (text.empty()) return {0, 0};
  int lines = 1, longest = 0, current = 0;
  for (char c : text) {
    if (c == '\n') {
      ++lines;
      current = 0;
    } else {
      longest = std::max(longest, ++current);
    }
  }
  // The last column of spacing after the final glyph is not counted.
  return {longest > 0 ? (longest * kAdvance - 1) * scale : 0,
          ((lines - 1) * kLineHeight + kGlyphH) * scale};
}

void draw_text(Image& image, int x, int y, const std::string& text, Rgba colour, int scale) {
  scale = std::max(scale, 1);
  int cx = x, cy = y;
  for (char c : text) {
    if (c == '\n') {
      cx = x;
      cy += kLineHeight * scale;
      continue;
    }
    const auto& rows = glyph(c);
    for (int r = 0; r < kGlyphH; ++r) {
      for (int col = 0; col < kGlyphW; ++col) {
        if (rows[r] & (1u << (kGlyphW - 1 - col)))
          fill_rect(image, cx + col * scale, cy + r * scale, scale, scale, colour);
      }
    }
    cx += kAdvance * scale;
  }
}

Image titled(const Image& image, const std::string& title, int scale, Rgba text, Rgba background) {
  scale = std::max(scale, 1);
  const TextSize ts = text_size(title, scale);
  const int pad_y = 4 * scale;
  const int strip = ts.height + 2 * pad_y;
  Image out(std::max(image.width(), ts.width + 2 * pad_y), image.height() + strip, background);
  draw_text(out, (out.width() - ts.width) / 2, pad_y, title, text, scale);
  blit(out, image, (out.width() - image.width()) / 2, strip);
  return out;
}

}  // namespace sabiom
