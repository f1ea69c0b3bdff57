// PC2 point caches (Blender's Mesh Cache modifier, 3ds Max): write and read.
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

namespace sabiom {
namespace {

constexpr char kSignature[12] = {'P', 'O', 'I', 'N', 'T', 'C', 'A', 'C', 'H', 'E', '2', '\0'};
constexpr std::size_t kHeaderBytes = 32;

void put_u32(std::string& out, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) out.push_back(static_cast<char>((v >> (8 * k)) & 0xffu));
}
void put_f32(std::string& out, float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(out, v);
}
std::uint32_t get_u32(const std::string& in, std::size_t at) {
  std::uint32_t v = 0;
  for (int k = 0; k < 4; ++k)
    v |= static_cast<std::uint32_t>(static_cast<unsigned char>(in[at + k])) << (8 * k);
  return v;
}
float get_f32(const std::string& in, std::size_t at) {
  const std::uint32_t v = get_u32(in, at);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}

std::string errno_text(int err) { return std::generic_category().message(err); }

}  // namespace

void write_pc2(const std::string& path, const PointCache& c) {
  if (path.empty()) throw Error("write_pc2: empty file name");
  if (c.frames.empty()) throw file_error(path, "point cache has no samples");
  const std::size_t points = c.frames[0].size();
  if (points == 0) throw file_error(path, "point cache sample 0 has no points");
  const auto max_int = static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max());
  if (points > max_int || c.frames.size() > max_int)
    throw file_error(path, "point cache too large for PC2 (32-bit counts)");
  if (!std::isfinite(c.start_frame) || !std::isfinite(static_cast<float>(c.start_frame))) {
    throw file_error(path, "point cache start_frame is not finite");
  }
  if (!(c.sample_rate > 0) || !std::isfinite(static_cast<float>(c.sample_rate))) {
    std::ostringstream s;
    s << "point cache sample_rate = " << c.sample_rate << ": must be > 0 (frames per sample)";
    throw file_error(path, s.str());
  }
  std::string b;
  b.reserve(kHeaderBytes + c.frames.size() * points * 12);
  b.append(kSignature, sizeof kSignature);
  put_u32(b, 1);  // file version
  put_u32(b, static_cast<std::uint32_t>(points));
  put_f32(b, static_cast<float>(c.start_frame));
  put_f32(b, static_cast<float>(c.sample_rate));
  put_u32(b, static_cast<std::uint32_t>(c.frames.size()));
  for (std::size_t f = 0; f < c.frames.size(); ++f) {
    if (c.frames[f].size() != points) {
      throw file_error(path, "point cache sample " + std::to_string(f) + " has " +
                                 std::to_string(c.frames[f].size()) + " points, sample 0 has " +
                                 std::to_string(points));
    }
    for (std::size_t i = 0; i < points; ++i) {
      const Vec3& p = c.frames[f][i];
      for (int k = 0; k < 3; ++k) {
        const float v = static_cast<float>(p[k]);
        if (!std::isfinite(v)) {
          throw file_error(path, "point cache sample " + std::to_string(f) + " point " +
                                     std::to_string(i) + " is not finite");
        }
        put_f32(b, v);
      }
    }
  }
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) throw file_error(path, "cannot open file for writing: " + errno_text(errno));
  const bool ok = std::fwrite(b.data(), 1, b.size(), f) == b.size();
  const int err = errno;
  if (std::fclose(f) != 0 || !ok) {
    throw file_error(path, "error while writing file: " + errno_text(ok ? errno : err));
  }
}

PointCache read_pc2(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw file_error(path, "cannot open file for reading: " + errno_text(errno));
  const std::string b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (b.size() < kHeaderBytes)
    throw file_error(path, "truncated PC2 header (" + std::to_string(b.size()) + " bytes)");
  if (std::memcmp(b.data(), kSignature, sizeof kSignature) != 0)
    throw file_error(path, "not a PC2 file (no \"POINTCACHE2\" signature)");
  const std::uint32_t version = get_u32(b, 12);
  if (version != 1)
    throw file_error(path, "PC2 version " + std::to_string(version) + ", expected 1");
  const std::uint32_t points = get_u32(b, 16);
  const std::uint32_t samples = get_u32(b, 28);
  PointCache c;
  c.start_frame = get_f32(b, 20);
  c.sample_rate = get_f32(b, 24);
  if (points == 0 || samples == 0 || points > 0x7fffffffu || samples > 0x7fffffffu)
    throw file_error(path, "PC2 header gives " + std::to_string(points) + " points and " +
                               std::to_string(samples) + " samples");
  // Points x samples < 2^62 (both under 2^31) cannot wrap around, 12 times it can: compare the
  // count of coordinates the file holds instead of its size.
  const std::uint64_t values = static_cast<std::uint64_t>(points) * samples;
  const std::uint64_t held = b.size() - kHeaderBytes;
  if (held % 12 != 0 || held / 12 != values) {
    const std::string need = values <= (UINT64_MAX - kHeaderBytes) / 12
                                 ? std::to_string(kHeaderBytes + values * 12)
                                 : "more than 2^64";
    throw file_error(path, "PC2 file has " + std::to_string(b.size()) + " bytes, its header (" +
                               std::to_string(points) + " points, " + std::to_string(samples) +
                               " samples) needs " + need);
  }
  c.frames.assign(samples, std::vector<Vec3>(points));
  std::size_t at = kHeaderBytes;
  for (auto& frame : c.frames) {
    for (Vec3& p : frame) {
      for (int k = 0; k < 3; ++k, at += 4) p[k] = get_f32(b, at);
    }
  }
  return c;
}

}  // namespace sabiom
