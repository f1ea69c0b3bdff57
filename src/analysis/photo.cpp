// Faces in photographs with dlib (photo.hpp).
#include <sabiom/analysis/photo.hpp>

// dlib's headers live in /usr/include (system headers: their warnings are not ours).
#include <dlib/image_io.h>
#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_transforms.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <sabiom/core/error.hpp>
#include <sstream>
#include <string>

namespace sabiom {

namespace {

using DlibImage = dlib::array2d<dlib::rgb_pixel>;

// Photographs larger than this are refused before dlib allocates them (its loaders trust the
// header's size): a side as sabiom::Image allows, and a pixel count well above cameras' (and
// the RGB copies' memory within a few hundred MB).
constexpr std::uint64_t kMaxPhotoSide = 32768;
constexpr std::uint64_t kMaxPhotoPixels = 100'000'000;

std::uint64_t be16(const std::string& b, std::size_t at) {
  return (static_cast<std::uint64_t>(static_cast<unsigned char>(b[at])) << 8) |
         static_cast<unsigned char>(b[at + 1]);
}
std::uint64_t be32(const std::string& b, std::size_t at) {
  return (be16(b, at) << 16) | be16(b, at + 2);
}
std::uint64_t le32(const std::string& b, std::size_t at) {
  std::uint64_t v = 0;
  for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(b[at + k]);
  return v;
}

// The width and height that the header of a PNG, BMP or JPEG file announces (false when the
// start of the file shows none: then the loader's own checks decide).
bool announced_size(const std::string& head, std::uint64_t& width, std::uint64_t& height) {
  if (head.size() >= 24 && head.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0 &&
      head.compare(12, 4, "IHDR") == 0) {
    width = be32(head, 16);
    height = be32(head, 20);
    return true;
  }
  if (head.size() >= 26 && head.compare(0, 2, "BM") == 0) {
    // BITMAPINFOHEADER: the width as dlib reads it (unsigned 32-bit: a negative one is huge),
    // the height signed (negative: rows top-down).
    width = le32(head, 18);
    height = static_cast<std::uint64_t>(
        std::abs(static_cast<std::int64_t>(static_cast<std::int32_t>(le32(head, 22)))));
    return true;
  }
  if (head.size() >= 4 && static_cast<unsigned char>(head[0]) == 0xFF &&
      static_cast<unsigned char>(head[1]) == 0xD8) {
    // JPEG: the first start-of-frame segment (SOF0-SOF15 but DHT, JPG and DAC) holds the size.
    // Markers are found as libjpeg finds them: bytes before a 0xFF are skipped, fill bytes too.
    std::size_t at = 2;
    while (at < head.size()) {
      if (static_cast<unsigned char>(head[at]) != 0xFF) {
        ++at;
        continue;
      }
      while (at < head.size() && static_cast<unsigned char>(head[at]) == 0xFF) ++at;
      if (at + 3 > head.size()) return false;
      const unsigned marker = static_cast<unsigned char>(head[at++]);
      if (marker == 0xDA || marker == 0xD9) return false;  // start of scan, end: no frame
      if (marker == 0x01 || marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7)) continue;
      const bool sof =
          marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
      if (sof) {
        if (at + 7 > head.size()) return false;
        height = be16(head, at + 3);
        width = be16(head, at + 5);
        return true;
      }
      at += static_cast<std::size_t>(be16(head, at));
    }
  }
  return false;
}

// Throws file_error(path, ...) when the file's header announces a photograph beyond the limits.
void check_announced_size(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  // The first MB: a JPEG's frame header may follow up to 64 KB of each APPn segment.
  std::string head(1 << 20, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  std::uint64_t width = 0, height = 0;
  if (!announced_size(head, width, height)) return;
  if (width > kMaxPhotoSide || height > kMaxPhotoSide || width * height > kMaxPhotoPixels) {
    throw file_error(path, "its header announces an image of " + std::to_string(width) + " x " +
                               std::to_string(height) + " pixels, more than a photograph's " +
                               std::to_string(kMaxPhotoSide) + " a side and " +
                               std::to_string(kMaxPhotoPixels / 1'000'000) + " megapixels");
  }
}

DlibImage to_dlib(const Image& image) {
  DlibImage out(image.height(), image.width());
  for (int y = 0; y < image.height(); ++y) {
    const Rgba* row = image.row(y);
    for (int x = 0; x < image.width(); ++x) {
      // Transparent pixels over white, as the photograph would be shown.
      const double a = row[x].a / 255.0;
      auto blend = [a](std::uint8_t c) {
        return static_cast<unsigned char>(std::lround(a * c + (1 - a) * 255));
      };
      out[y][x] = dlib::rgb_pixel(blend(row[x].r), blend(row[x].g), blend(row[x].b));
    }
  }
  return out;
}

// The shape predictor, loaded once per process per path (the model is ~100 MB).
const dlib::shape_predictor& predictor(const std::string& path) {
  static std::mutex mutex;
  static std::string loaded_path;
  static std::unique_ptr<dlib::shape_predictor> model;
  std::lock_guard<std::mutex> lock(mutex);
  if (model && loaded_path == path) return *model;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw file_error(path,
                     "dlib's 68-point face landmark model is missing (install Debian's "
                     "libdlib-data, or set SABIOM_DLIB_PREDICTOR)");
  auto sp = std::make_unique<dlib::shape_predictor>();
  try {
    dlib::deserialize(path) >> *sp;
  } catch (const std::exception& e) {
    throw file_error(path, std::string("not a dlib shape predictor: ") + e.what());
  }
  if (sp->num_parts() != kDlibPoints) {
    throw file_error(path, "the shape predictor has " + std::to_string(sp->num_parts()) +
                               " points, not the 68 of iBUG 300-W");
  }
  model = std::move(sp);
  loaded_path = path;
  return *model;
}

dlib::frontal_face_detector& detector() {
  static dlib::frontal_face_detector d = dlib::get_frontal_face_detector();
  return d;
}

struct Detection {
  double score = 0;
  dlib::rectangle rect;
};

std::vector<Detection> detect(const DlibImage& img, int upsample) {
  static std::mutex mutex;  // the detector is not thread-safe
  std::lock_guard<std::mutex> lock(mutex);
  std::vector<dlib::rect_detection> dets;
  if (upsample <= 0) {
    detector()(img, dets);
  } else {
    DlibImage up;
    dlib::assign_image(up, img);
    dlib::pyramid_down<2> pyr;
    for (int i = 0; i < upsample; ++i) dlib::pyramid_up(up, pyr);
    detector()(up, dets);
    for (auto& d : dets) {
      dlib::drectangle r = d.rect;
      for (int i = 0; i < upsample; ++i) r = pyr.rect_down(r);
      d.rect = dlib::rectangle(
          static_cast<long>(std::lround(r.left())), static_cast<long>(std::lround(r.top())),
          static_cast<long>(std::lround(r.right())), static_cast<long>(std::lround(r.bottom())));
    }
  }
  std::vector<Detection> out;
  for (const auto& d : dets) out.push_back({d.detection_confidence, d.rect});
  std::sort(out.begin(), out.end(), [](const Detection& a, const Detection& b) {
    return a.rect.left() + a.rect.right() < b.rect.left() + b.rect.right();
  });
  return out;
}

Vec2 mean_point(const std::array<Vec2, kDlibPoints>& p, int first, int count) {
  Vec2 m = Vec2::Zero();
  for (int i = first; i < first + count; ++i) m += p[i];
  return m / count;
}

}  // namespace

Vec2 PlaneTransform::to_normalised(const Vec2& pixel) const {
  const Vec2 d = pixel - origin_px;
  // Pixel y goes down: flip to y up, then undo the roll.
  const Vec2 q(d.x(), -d.y());
  const double c = std::cos(roll_rad), s = std::sin(roll_rad);
  return Vec2(c * q.x() + s * q.y(), -s * q.x() + c * q.y()) / eye_distance_px;
}

Vec2 PlaneTransform::to_pixel(const Vec2& n) const {
  const double c = std::cos(roll_rad), s = std::sin(roll_rad);
  const Vec2 q = Vec2(c * n.x() - s * n.y(), s * n.x() + c * n.y()) * eye_distance_px;
  return origin_px + Vec2(q.x(), -q.y());
}

PlaneTransform eye_transform(const Vec2& eye_right_px, const Vec2& eye_left_px) {
  const Vec2 d = eye_left_px - eye_right_px;
  const double dist = d.norm();
  if (!(dist > 1e-9) || !d.allFinite())
    throw Error("the eye centres coincide: cannot normalise the pose");
  PlaneTransform t;
  t.origin_px = 0.5 * (eye_right_px + eye_left_px);
  t.roll_rad = std::atan2(-d.y(), d.x());  // y up
  t.eye_distance_px = dist;
  return t;
}

std::string default_predictor_path() {
  const char* env = std::getenv("SABIOM_DLIB_PREDICTOR");
  if (env != nullptr && *env != '\0') return env;
  return "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";
}

Image load_photo(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw file_error(path, "no such file");
  if (!std::filesystem::is_regular_file(path, ec)) throw file_error(path, "not a regular file");
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw file_error(path, "cannot open");
    char c;
    if (!in.get(c)) throw file_error(path, "empty file: not an image");
  }
  check_announced_size(path);
  DlibImage img;
  try {
    dlib::load_image(img, path);
  } catch (const dlib::image_load_error& e) {
    std::string why = e.what();
    while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
    throw file_error(path, "not a readable image (PNG, JPEG or BMP): " + why);
  } catch (const std::exception& e) {
    throw file_error(path, std::string("cannot read the image: ") + e.what());
  }
  if (img.nr() < 1 || img.nc() < 1) throw file_error(path, "empty image");
  Image out(static_cast<int>(img.nc()), static_cast<int>(img.nr()));
  for (int y = 0; y < out.height(); ++y) {
    Rgba* row = out.row(y);
    for (int x = 0; x < out.width(); ++x) {
      const dlib::rgb_pixel& p = img[y][x];
      row[x] = {p.red, p.green, p.blue, 255};
    }
  }
  return out;
}

PhotoFace detect_face(const Image& image, const std::string& what, const PhotoOptions& options) {
  if (image.empty()) throw file_error(what, "empty image");
  if (options.upsample < -1 || options.upsample > 2)
    throw Error("upsample " + std::to_string(options.upsample) + ": give -1 (automatic) or 0-2");
  const std::string model_path =
      options.predictor.empty() ? default_predictor_path() : options.predictor;
  const dlib::shape_predictor& sp = predictor(model_path);
  const DlibImage img = to_dlib(image);
  std::vector<Detection> dets;
  if (options.upsample >= 0) {
    dets = detect(img, options.upsample);
  } else {
    dets = detect(img, 0);
    const bool found = std::any_of(
        dets.begin(), dets.end(), [&](const Detection& d) { return d.score >= options.min_score; });
    if (!found && std::max(image.width(), image.height()) < 1200) dets = detect(img, 1);
  }
  dets.erase(std::remove_if(dets.begin(), dets.end(),
                            [&](const Detection& d) { return d.score < options.min_score; }),
             dets.end());
  if (dets.empty()) {
    std::ostringstream msg;
    msg << "no face found in the " << image.width() << "x" << image.height()
        << " image (dlib's frontal face detector needs a roughly frontal, upright face at least "
           "~40 px across)";
    throw file_error(what, msg.str());
  }
  const int n = static_cast<int>(dets.size());
  if (options.person < 0 && n > 1) {
    std::ostringstream msg;
    msg << n << " faces found (left to right, boxes left,top,width,height in px:";
    for (int i = 0; i < n; ++i) {
      const auto& r = dets[i].rect;
      msg << (i ? "; " : " ") << i + 1 << ": " << r.left() << "," << r.top() << "," << r.width()
          << "," << r.height();
    }
    msg << "): crop the photograph to one face, or choose one (--person 1.." << n << ")";
    throw file_error(what, msg.str());
  }
  if (options.person >= n) {
    throw file_error(what, "--person " + std::to_string(options.person + 1) + ": only " +
                               std::to_string(n) + (n == 1 ? " face" : " faces") + " found");
  }
  const int pick = options.person < 0 ? 0 : options.person;
  const Detection& det = dets[pick];
  const dlib::full_object_detection shape = sp(img, det.rect);
  PhotoFace f;
  f.source = what;
  f.width = image.width();
  f.height = image.height();
  f.index = pick;
  f.faces_found = n;
  f.box = {static_cast<int>(det.rect.left()), static_cast<int>(det.rect.top()),
           static_cast<int>(det.rect.width()), static_cast<int>(det.rect.height())};
  f.detection_score = det.score;
  for (int i = 0; i < kDlibPoints; ++i) {
    const dlib::point p = shape.part(i);
    // dlib's points are pixel indices; pixel (i, j) covers [i, i + 1): its centre is + 0.5.
    f.pixel[i] = Vec2(p.x() + 0.5, p.y() + 0.5);
  }
  f.eye_right_px = mean_point(f.pixel, 36, 6);
  f.eye_left_px = mean_point(f.pixel, 42, 6);
  if (f.eye_left_px.x() <= f.eye_right_px.x()) {
    throw file_error(what,
                     "the face's left eye lies left of its right eye in the image: a mirrored or "
                     "upside-down photograph is not supported");
  }
  f.transform = eye_transform(f.eye_right_px, f.eye_left_px);
  for (int i = 0; i < kDlibPoints; ++i) f.normalised[i] = f.transform.to_normalised(f.pixel[i]);
  return f;
}

PhotoFace detect_face(const std::string& path, const PhotoOptions& options) {
  return detect_face(load_photo(path), path, options);
}

Image normalised_crop(const Image& image, const PlaneTransform& transform, double x0, double y0,
                      double px_per_unit, int width, int height, Rgba background) {
  if (!(px_per_unit > 0)) throw Error("normalised_crop: the scale must be > 0");
  Image out(width, height, background);
  if (image.empty()) return out;
  const int w = image.width(), h = image.height();
  for (int j = 0; j < height; ++j) {
    Rgba* row = out.row(j);
    for (int i = 0; i < width; ++i) {
      const Vec2 n(x0 + (i + 0.5) / px_per_unit, y0 - (j + 0.5) / px_per_unit);
      const Vec2 p = transform.to_pixel(n) - Vec2(0.5, 0.5);  // pixel centres at + 0.5
      const double fx = std::floor(p.x()), fy = std::floor(p.y());
      const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
      if (ix < -1 || iy < -1 || ix >= w || iy >= h) continue;
      const double ax = p.x() - fx, ay = p.y() - fy;
      double acc[4] = {0, 0, 0, 0};
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          const double wgt = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
          const int sx = ix + dx, sy = iy + dy;
          const Rgba c = image.contains(sx, sy) ? image.at(sx, sy) : background;
          acc[0] += wgt * c.r;
          acc[1] += wgt * c.g;
          acc[2] += wgt * c.b;
          acc[3] += wgt * c.a;
        }
      }
      auto b = [](double v) {
        return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
      };
      row[i] = {b(acc[0]), b(acc[1]), b(acc[2]), b(acc[3])};
    }
  }
  return out;
}

}  // namespace sabiom
