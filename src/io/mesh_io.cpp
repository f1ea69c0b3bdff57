// Reading and writing triangle meshes (OBJ, PLY, glTF / GLB) and landmark files.
//
// All readers work on the whole file held in memory and check every access against its size, so
// truncated or corrupt files end in a sabiom::Error naming the file, never in undefined behaviour.

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <initializer_list>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sabiom/core/error.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

// tinygltf: its implementation lives in this translation unit only.
#define TINYGLTF_IMPLEMENTATION
#include "core/json_limits.hpp"
#include "tinygltf.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;

constexpr auto kMaxInt = static_cast<std::uint64_t>(std::numeric_limits<int>::max());

// ------------------------------------------------------------------------------------------------
// Small helpers

std::string errno_message(int err) { return std::generic_category().message(err); }

// Reads the whole file, or throws naming the file (missing, a directory, unreadable).
std::string read_whole_file(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec && ec != std::errc::no_such_file_or_directory) {
    throw file_error(path, "cannot access file: " + ec.message());
  }
  if (!fs::exists(st)) throw file_error(path, "file not found");
  if (fs::is_directory(st)) throw file_error(path, "is a directory, not a file");

  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw file_error(path, "cannot open file for reading: " + errno_message(errno));
  std::string data;
  std::array<char, 1 << 16> chunk{};
  while (true) {
    const std::size_t n = std::fread(chunk.data(), 1, chunk.size(), f);
    data.append(chunk.data(), n);
    if (n < chunk.size()) break;
  }
  const bool failed = std::ferror(f) != 0;
  const int err = errno;
  std::fclose(f);
  if (failed) throw file_error(path, "error while reading file: " + errno_message(err));
  return data;
}

std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

void split_whitespace(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
}

// Quotes a token for an error message, shortened if long and with control bytes replaced.
std::string quote_token(std::string_view s) {
  constexpr std::size_t kMax = 40;
  std::string out = "'";
  for (std::size_t i = 0; i < s.size() && i < kMax; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    out += (c < 0x20 || c >= 0x7f) ? '?' : static_cast<char>(c);
  }
  if (s.size() > kMax) out += "...";
  out += "'";
  return out;
}

// Locale-independent number parsing; the whole token must be a number.
enum class ParseResult { kOk, kMalformed, kOutOfRange };

ParseResult parse_double(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty() || s.front() == '+') return ParseResult::kMalformed;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  if (ptr != end) return ParseResult::kMalformed;
  if (ec == std::errc::result_out_of_range) return ParseResult::kOutOfRange;
  return ec == std::errc() ? ParseResult::kOk : ParseResult::kMalformed;
}

ParseResult parse_int64(std::string_view s, std::int64_t& out) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty() || s.front() == '+') return ParseResult::kMalformed;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  if (ptr != end) return ParseResult::kMalformed;
  if (ec == std::errc::result_out_of_range) return ParseResult::kOutOfRange;
  return ec == std::errc() ? ParseResult::kOk : ParseResult::kMalformed;
}

std::string fmt_g9(double v) {
  std::array<char, 64> buf{};
  const auto r =
      std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::general, 9);
  return std::string(buf.data(), r.ptr);
}

void append_g9(std::string& out, double v) {
  std::array<char, 64> buf{};
  const auto r =
      std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::general, 9);
  out.append(buf.data(), r.ptr);
}

void append_int(std::string& out, long long v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), r.ptr);
}

std::string fmt_vec(const Vec3& p) {
  return fmt_g9(p.x()) + " " + fmt_g9(p.y()) + " " + fmt_g9(p.z());
}

// Scales and checks a vertex; `where` locates it in the file (may be empty).
Vec3 finish_vertex(const std::string& path, const Vec3& raw, double scale, std::size_t index,
                   const std::string& where) {
  const Vec3 p = raw * scale;
  if (!p.allFinite()) {
    throw file_error(path, "vertex " + std::to_string(index) + where +
                               " has a non-finite coordinate (" + fmt_vec(raw) + ")");
  }
  return p;
}

void check_not_empty(const std::string& path, const TriMesh& mesh) {
  if (mesh.positions.empty()) throw file_error(path, "no vertices");
  if (mesh.triangles.empty()) throw file_error(path, "no triangles");
}

void check_counts(const std::string& path, std::size_t vertices, std::size_t triangles) {
  if (vertices > kMaxInt) throw file_error(path, "too many vertices");
  if (triangles > kMaxInt) throw file_error(path, "too many triangles");
}

// Swaps bytes in place when the file's byte order differs from the host's.
void to_host_order(unsigned char* bytes, std::size_t n, bool file_little_endian) {
  const bool host_little = std::endian::native == std::endian::little;
  if (host_little != file_little_endian) std::reverse(bytes, bytes + n);
}

// ------------------------------------------------------------------------------------------------
// OBJ

// Parses one OBJ index (1-based, or negative relative to `count`) into a 0-based index.
int resolve_obj_index(const std::string& path, std::string_view token, std::size_t count,
                      const char* kind, long line, std::size_t face) {
  const std::string where =
      "line " + std::to_string(line) + ", face " + std::to_string(face) + ": ";
  std::int64_t value = 0;
  if (parse_int64(token, value) != ParseResult::kOk) {
    throw file_error(path, where + "malformed " + kind + " index " + quote_token(token));
  }
  const auto n = static_cast<std::int64_t>(count);
  const std::int64_t resolved = value > 0 ? value - 1 : n + value;
  if (value == 0 || resolved < 0 || resolved >= n) {
    throw file_error(path, where + kind + " index " + std::to_string(value) + " is out of range (" +
                               std::to_string(count) + " defined so far)");
  }
  return static_cast<int>(resolved);
}

// Reads an OBJ file line by line: positions, texture coordinates and faces (fanned into
// triangles); each vertex takes the texture coordinate of the first face corner that names one.
struct ObjReader {
  ObjReader(const std::string& p, const std::string& d, double s) : path(p), data(d), scale(s) {}

  const std::string& path;
  const std::string& data;
  double scale;
  TriMesh mesh;
  std::vector<Vec2> texcoords;
  std::vector<int> vertex_texcoord;  // per vertex: texcoord of the first corner using it, or -1
  std::vector<std::string_view> tokens;
  std::vector<std::array<int, 2>> corners;
  std::string joined;
  std::size_t face_count = 0;
  long line_no = 0;
  std::size_t pos = 0;

  bool next_line(std::string_view& line) {
    if (pos >= data.size()) return false;
    std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) end = data.size();
    line = std::string_view(data).substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    return true;
  }

  // `line` with the lines it continues (a trailing backslash) appended.
  std::string_view join_continued(std::string_view line) {
    if (line.empty() || line.back() != '\\') return line;
    joined.assign(line.substr(0, line.size() - 1));
    std::string_view more;
    while (next_line(more)) {
      const bool again = !more.empty() && more.back() == '\\';
      joined += ' ';
      joined.append(again ? more.substr(0, more.size() - 1) : more);
      if (!again) break;
    }
    return joined;
  }

  double number(std::size_t i, const char* what, const std::string& where) const {
    double v = 0.0;
    const ParseResult r = parse_double(tokens[i], v);
    if (r != ParseResult::kOk) {
      throw file_error(
          path, where +
                    (r == ParseResult::kOutOfRange ? "number out of range " : "malformed number ") +
                    quote_token(tokens[i]) + " in " + what);
    }
    return v;
  }

  void read_vertex(const std::string& where, long first_line) {
    if (tokens.size() < 4) throw file_error(path, where + "vertex needs 3 coordinates");
    const Vec3 raw(number(1, "vertex", where), number(2, "vertex", where),
                   number(3, "vertex", where));
    mesh.positions.push_back(finish_vertex(path, raw, scale, mesh.positions.size(),
                                           " (line " + std::to_string(first_line) + ")"));
    vertex_texcoord.push_back(-1);
    if (mesh.positions.size() > kMaxInt) throw file_error(path, "too many vertices");
  }

  void read_texcoord(const std::string& where) {
    if (tokens.size() < 2) throw file_error(path, where + "texture coordinate needs a value");
    const double u = number(1, "texture coordinate", where);
    const double v = tokens.size() >= 3 ? number(2, "texture coordinate", where) : 0.0;
    texcoords.emplace_back(u, v);
    if (texcoords.size() > kMaxInt) throw file_error(path, "too many texture coordinates");
  }

  // One face corner "v", "v/vt", "v//vn" or "v/vt/vn": its vertex and texcoord (or -1).
  std::array<int, 2> corner(std::string_view tok, long first_line, std::size_t face) const {
    const std::size_t slash = tok.find('/');
    const std::string_view vpart = tok.substr(0, slash);
    std::array<int, 2> c{
        resolve_obj_index(path, vpart, mesh.positions.size(), "vertex", first_line, face), -1};
    if (slash != std::string_view::npos) {
      std::string_view rest = tok.substr(slash + 1);
      const std::string_view tpart = rest.substr(0, rest.find('/'));
      if (!tpart.empty()) {
        c[1] = resolve_obj_index(path, tpart, texcoords.size(), "texture coordinate", first_line,
                                 face);
      }
    }
    return c;
  }

  void read_face(const std::string& where, long first_line) {
    const std::size_t face = face_count++;
    if (tokens.size() < 4) {
      throw file_error(path, where + "face " + std::to_string(face) + " has " +
                                 std::to_string(tokens.size() - 1) +
                                 " vertices (at least 3 needed)");
    }
    corners.clear();
    for (std::size_t i = 1; i < tokens.size(); ++i)
      corners.push_back(corner(tokens[i], first_line, face));
    for (const auto& c : corners) {
      if (c[1] >= 0 && vertex_texcoord[static_cast<std::size_t>(c[0])] < 0) {
        vertex_texcoord[static_cast<std::size_t>(c[0])] = c[1];
      }
    }
    for (std::size_t i = 1; i + 1 < corners.size(); ++i) {
      mesh.triangles.push_back(Tri{corners[0][0], corners[i][0], corners[i + 1][0]});
    }
    if (mesh.triangles.size() > kMaxInt) throw file_error(path, "too many triangles");
  }

  TriMesh read() {
    std::string_view line;
    while (next_line(line)) {
      const long first_line = line_no;
      line = join_continued(line);
      const std::size_t hash = line.find('#');
      if (hash != std::string_view::npos) line = line.substr(0, hash);
      split_whitespace(line, tokens);
      if (tokens.empty()) continue;
      const std::string_view kw = tokens[0];
      const std::string where = "line " + std::to_string(first_line) + ": ";
      if (kw == "v") {
        read_vertex(where, first_line);
      } else if (kw == "vt") {
        read_texcoord(where);
      } else if (kw == "f" || kw == "fo") {
        read_face(where, first_line);
      }
      // Everything else (vn, vp, g, o, s, usemtl, mtllib, l, p, ...) is irrelevant here.
    }
    check_not_empty(path, mesh);
    if (!texcoords.empty()) {
      mesh.uv.assign(mesh.positions.size(), Vec2::Zero());
      for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
        if (vertex_texcoord[i] >= 0)
          mesh.uv[i] = texcoords[static_cast<std::size_t>(vertex_texcoord[i])];
      }
    }
    return std::move(mesh);
  }
};

TriMesh load_obj(const std::string& path, const std::string& data, double scale) {
  return ObjReader(path, data, scale).read();
}

// ------------------------------------------------------------------------------------------------
// PLY

enum class PlyType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

bool parse_ply_type(std::string_view s, PlyType& t) {
  static const std::pair<std::string_view, PlyType> kTypes[] = {
      {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUInt8},
      {"uint8", PlyType::kUInt8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUInt16},  {"uint16", PlyType::kUInt16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},    {"uint", PlyType::kUInt32},     {"uint32", PlyType::kUInt32},
      {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const auto& [name, type] : kTypes) {
    if (s == name) {
      t = type;
      return true;
    }
  }
  return false;
}

std::size_t ply_type_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUInt8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUInt16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUInt32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 1;
}

bool ply_type_is_integer(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kUInt8;
  PlyType type = PlyType::kFloat32;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

// Reads scalar values from the data section, binary or ASCII, with bounds checks.
class PlyReader {
 public:
  PlyReader(const std::string& path, std::string_view data, PlyFormat format, long first_line)
      : path_(path), data_(data), format_(format), line_(first_line) {}

  void set_item(const std::string* element, std::uint64_t item, std::uint64_t count) {
    element_ = element;
    item_ = item;
    count_ = count;
  }

  double read(PlyType t) {
    if (format_ == PlyFormat::kAscii) return read_ascii(t);
    const std::size_t n = ply_type_size(t);
    if (data_.size() - pos_ < n) truncated();
    std::array<unsigned char, 8> b{};
    std::memcpy(b.data(), data_.data() + pos_, n);
    pos_ += n;
    to_host_order(b.data(), n, format_ == PlyFormat::kBinaryLittleEndian);
    switch (t) {
      case PlyType::kInt8:
        return static_cast<double>(from_bytes<std::int8_t>(b));
      case PlyType::kUInt8:
        return static_cast<double>(from_bytes<std::uint8_t>(b));
      case PlyType::kInt16:
        return static_cast<double>(from_bytes<std::int16_t>(b));
      case PlyType::kUInt16:
        return static_cast<double>(from_bytes<std::uint16_t>(b));
      case PlyType::kInt32:
        return static_cast<double>(from_bytes<std::int32_t>(b));
      case PlyType::kUInt32:
        return static_cast<double>(from_bytes<std::uint32_t>(b));
      case PlyType::kFloat32:
        return static_cast<double>(from_bytes<float>(b));
      case PlyType::kFloat64:
        return from_bytes<double>(b);
    }
    return 0.0;
  }

  void skip(PlyType t, std::uint64_t n) {
    if (format_ == PlyFormat::kAscii) {
      for (std::uint64_t i = 0; i < n; ++i) read_ascii(t);
      return;
    }
    const std::uint64_t remaining = data_.size() - pos_;
    const std::uint64_t size = ply_type_size(t);
    if (n > remaining / size) truncated();
    pos_ += static_cast<std::size_t>(n * size);
  }

  // Reads a list count and checks it is a non-negative integer.
  std::uint64_t read_count(PlyType t) {
    const double c = read(t);
    if (!(c >= 0.0) || c != std::floor(c) || c > 4294967295.0) {
      throw file_error(path_, context() + ": invalid list length " + fmt_g9(c));
    }
    return static_cast<std::uint64_t>(c);
  }

  std::string context() const {
    std::string s = format_ == PlyFormat::kAscii ? "line " + std::to_string(line_) + ", " : "";
    return s + "element '" + (element_ ? *element_ : std::string()) + "' item " +
           std::to_string(item_);
  }

 private:
  template <class T>
  static T from_bytes(const std::array<unsigned char, 8>& b) {
    T v;
    std::memcpy(&v, b.data(), sizeof(T));
    return v;
  }

  [[noreturn]] void truncated() const {
    const std::string e = element_ ? *element_ : std::string();
    throw file_error(path_, std::string(format_ == PlyFormat::kAscii ? "" : "truncated binary ") +
                                "PLY: data ends in element '" + e + "' item " +
                                std::to_string(item_) + " of " + std::to_string(count_));
  }

  double read_ascii(PlyType t) {
    while (pos_ < data_.size() && is_space(data_[pos_])) {
      if (data_[pos_] == '\n') ++line_;
      ++pos_;
    }
    const std::size_t start = pos_;
    while (pos_ < data_.size() && !is_space(data_[pos_])) ++pos_;
    if (pos_ == start) {
      const std::string e = element_ ? *element_ : std::string();
      throw file_error(path_, "truncated PLY: file ends in element '" + e + "' item " +
                                  std::to_string(item_) + " of " + std::to_string(count_));
    }
    const std::string_view tok = data_.substr(start, pos_ - start);
    ParseResult r;
    double v = 0.0;
    if (ply_type_is_integer(t)) {
      std::int64_t i = 0;
      r = parse_int64(tok, i);
      v = static_cast<double>(i);
    } else {
      r = parse_double(tok, v);
    }
    if (r != ParseResult::kOk) {
      throw file_error(path_, context() + ": malformed number " + quote_token(tok));
    }
    return v;
  }

  const std::string& path_;
  std::string_view data_;
  PlyFormat format_;
  std::size_t pos_ = 0;
  long line_;
  const std::string* element_ = nullptr;
  std::uint64_t item_ = 0;
  std::uint64_t count_ = 0;
};

int find_property(const PlyElement& e, std::initializer_list<std::string_view> names, bool list) {
  for (std::string_view name : names) {
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      if (e.properties[i].name == name && e.properties[i].is_list == list) {
        return static_cast<int>(i);
      }
    }
  }
  return -1;
}

struct PlyHeader {
  std::vector<PlyElement> elements;
  PlyFormat format = PlyFormat::kAscii;
  std::size_t body = 0;  // where the data section starts
  long lines = 0;        // header lines, end_header included
};

PlyFormat parse_ply_format(const std::string& path, const std::string& where,
                           const std::vector<std::string_view>& tokens) {
  if (tokens.size() < 2) throw file_error(path, where + "missing format");
  if (tokens[1] == "ascii") return PlyFormat::kAscii;
  if (tokens[1] == "binary_little_endian") return PlyFormat::kBinaryLittleEndian;
  if (tokens[1] == "binary_big_endian") return PlyFormat::kBinaryBigEndian;
  throw file_error(path, where + "unknown format " + quote_token(tokens[1]));
}

PlyElement parse_ply_element(const std::string& path, const std::string& where,
                             const std::vector<std::string_view>& tokens) {
  if (tokens.size() < 3) throw file_error(path, where + "element needs a name and a count");
  PlyElement e;
  e.name = std::string(tokens[1]);
  std::int64_t count = 0;
  if (parse_int64(tokens[2], count) != ParseResult::kOk || count < 0) {
    throw file_error(path, where + "invalid element count " + quote_token(tokens[2]));
  }
  e.count = static_cast<std::uint64_t>(count);
  return e;
}

PlyProperty parse_ply_property(const std::string& path, const std::string& where,
                               const std::vector<std::string_view>& tokens) {
  PlyProperty p;
  if (tokens.size() >= 2 && tokens[1] == "list") {
    if (tokens.size() < 5 || !parse_ply_type(tokens[2], p.count_type) ||
        !parse_ply_type(tokens[3], p.type) || !ply_type_is_integer(p.count_type)) {
      throw file_error(path, where + "malformed list property");
    }
    p.is_list = true;
    p.name = std::string(tokens[4]);
  } else {
    if (tokens.size() < 3 || !parse_ply_type(tokens[1], p.type)) {
      throw file_error(path, where + "malformed property");
    }
    p.name = std::string(tokens[2]);
  }
  return p;
}

PlyHeader parse_ply_header(const std::string& path, const std::string& data) {
  PlyHeader h;
  std::optional<PlyFormat> format;
  std::vector<std::string_view> tokens;
  std::size_t pos = 0;
  long line_no = 0;
  bool ended = false;
  while (pos < data.size()) {
    std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) end = data.size();
    std::string_view line = std::string_view(data).substr(pos, end - pos);
    pos = std::min(end + 1, data.size());
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string where = "PLY header line " + std::to_string(line_no) + ": ";
    if (line_no == 1) {
      if (line != "ply") throw file_error(path, "not a PLY file (first line is not 'ply')");
      continue;
    }
    split_whitespace(line, tokens);
    if (tokens.empty()) continue;
    const std::string_view kw = tokens[0];
    if (kw == "end_header") {
      ended = true;
      break;
    } else if (kw == "comment" || kw == "obj_info") {
      continue;
    } else if (kw == "format") {
      format = parse_ply_format(path, where, tokens);
    } else if (kw == "element") {
      h.elements.push_back(parse_ply_element(path, where, tokens));
    } else if (kw == "property") {
      if (h.elements.empty()) throw file_error(path, where + "property before any element");
      h.elements.back().properties.push_back(parse_ply_property(path, where, tokens));
    } else {
      throw file_error(path, where + "unknown header keyword " + quote_token(kw));
    }
  }
  if (!ended) throw file_error(path, "truncated PLY header (no end_header)");
  if (!format) throw file_error(path, "PLY header has no format line");
  h.format = *format;
  h.body = pos;
  h.lines = line_no;
  return h;
}

// Which elements and properties carry the mesh (-1: none).
struct PlyLayout {
  int vertex_el = -1, face_el = -1;
  int px = -1, py = -1, pz = -1, pu = -1, pv = -1;
  int pf = -1;  // the face element's vertex index list
  std::uint64_t num_vertices = 0;
};

PlyLayout find_ply_layout(const std::string& path, const std::vector<PlyElement>& elements) {
  PlyLayout l;
  for (std::size_t i = 0; i < elements.size(); ++i) {
    if (elements[i].name == "vertex" && l.vertex_el < 0) l.vertex_el = static_cast<int>(i);
    if (elements[i].name == "face" && l.face_el < 0) l.face_el = static_cast<int>(i);
  }
  if (l.vertex_el < 0 || elements[static_cast<std::size_t>(l.vertex_el)].count == 0) {
    throw file_error(path, "no vertices");
  }
  const PlyElement& vel = elements[static_cast<std::size_t>(l.vertex_el)];
  l.px = find_property(vel, {"x"}, false);
  l.py = find_property(vel, {"y"}, false);
  l.pz = find_property(vel, {"z"}, false);
  if (l.px < 0 || l.py < 0 || l.pz < 0) {
    throw file_error(path, "PLY vertex element lacks x, y or z");
  }
  l.pu = find_property(vel, {"u", "s", "texture_u", "texture_s"}, false);
  l.pv = find_property(vel, {"v", "t", "texture_v", "texture_t"}, false);
  if (l.pu < 0 || l.pv < 0) l.pu = l.pv = -1;
  if (vel.count > kMaxInt) {
    throw file_error(path, "PLY header announces " + std::to_string(vel.count) +
                               " vertices, more than the " + std::to_string(kMaxInt) +
                               " a mesh can hold");
  }
  l.num_vertices = vel.count;
  if (l.face_el >= 0) {
    const PlyElement& fel = elements[static_cast<std::size_t>(l.face_el)];
    l.pf = find_property(fel, {"vertex_indices", "vertex_index"}, true);
    if (l.pf < 0 && fel.count > 0) {
      throw file_error(path, "PLY face element has no vertex_indices list");
    }
  }
  return l;
}

// Reads the `n` vertex indices of face `item` and fans them into triangles.
void read_ply_face(const std::string& path, PlyReader& reader, PlyType type, std::uint64_t n,
                   std::uint64_t item, std::uint64_t num_vertices, std::vector<int>& corners,
                   TriMesh& mesh) {
  if (n < 3) {
    throw file_error(path, "face " + std::to_string(item) + " has " + std::to_string(n) +
                               " vertices (at least 3 needed)");
  }
  corners.clear();
  for (std::uint64_t k = 0; k < n; ++k) {
    const double idx = reader.read(type);
    if (!(idx >= 0.0 && idx < static_cast<double>(num_vertices)) || idx != std::floor(idx)) {
      throw file_error(path, "face " + std::to_string(item) + ": vertex index " + fmt_g9(idx) +
                                 " is out of range [0, " + std::to_string(num_vertices) + ")");
    }
    corners.push_back(static_cast<int>(idx));
  }
  for (std::size_t k = 1; k + 1 < corners.size(); ++k) {
    mesh.triangles.push_back(Tri{corners[0], corners[k], corners[k + 1]});
  }
  if (mesh.triangles.size() > kMaxInt) throw file_error(path, "too many triangles");
}

TriMesh load_ply(const std::string& path, const std::string& data, double scale) {
  const PlyHeader header = parse_ply_header(path, data);
  const std::vector<PlyElement>& elements = header.elements;
  const PlyLayout l = find_ply_layout(path, elements);

  // Data.
  TriMesh mesh;
  const std::string_view body = std::string_view(data).substr(header.body);
  const std::uint64_t reserve = std::min<std::uint64_t>(l.num_vertices, body.size());
  mesh.positions.reserve(static_cast<std::size_t>(reserve));
  if (l.pu >= 0) mesh.uv.reserve(static_cast<std::size_t>(reserve));
  PlyReader reader(path, body, header.format, header.lines + 1);
  std::vector<double> values;
  std::vector<int> corners;
  for (std::size_t ei = 0; ei < elements.size(); ++ei) {
    const PlyElement& el = elements[ei];
    if (el.properties.empty()) continue;
    const bool is_vertex = static_cast<int>(ei) == l.vertex_el;
    const bool is_face = static_cast<int>(ei) == l.face_el;
    values.assign(el.properties.size(), 0.0);
    for (std::uint64_t item = 0; item < el.count; ++item) {
      reader.set_item(&el.name, item, el.count);
      for (std::size_t pi = 0; pi < el.properties.size(); ++pi) {
        const PlyProperty& prop = el.properties[pi];
        if (!prop.is_list) {
          values[pi] = reader.read(prop.type);
          continue;
        }
        const std::uint64_t n = reader.read_count(prop.count_type);
        if (!is_face || static_cast<int>(pi) != l.pf) {
          reader.skip(prop.type, n);
          continue;
        }
        read_ply_face(path, reader, prop.type, n, item, l.num_vertices, corners, mesh);
      }
      if (is_vertex) {
        const auto at = [&](int i) { return values[static_cast<std::size_t>(i)]; };
        mesh.positions.push_back(finish_vertex(path, Vec3(at(l.px), at(l.py), at(l.pz)), scale,
                                               mesh.positions.size(), ""));
        if (l.pu >= 0) mesh.uv.emplace_back(at(l.pu), at(l.pv));
      }
    }
  }
  check_not_empty(path, mesh);
  return mesh;
}

// ------------------------------------------------------------------------------------------------
// glTF / GLB

bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                  const unsigned char*, int, void*) {
  return true;  // images are irrelevant to geometry
}

std::uint32_t read_u32_le(const std::string& data, std::size_t at) {
  std::array<unsigned char, 4> b{};
  std::memcpy(b.data(), data.data() + at, 4);
  return static_cast<std::uint32_t>(b[0]) | (static_cast<std::uint32_t>(b[1]) << 8) |
         (static_cast<std::uint32_t>(b[2]) << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
}

// Checks the GLB container strictly before tinygltf sees it.
void check_glb(const std::string& path, const std::string& data) {
  if (data.size() < 20) throw file_error(path, "truncated GLB (header incomplete)");
  if (data.compare(0, 4, "glTF") != 0) throw file_error(path, "not a GLB file (bad magic)");
  const std::uint32_t version = read_u32_le(data, 4);
  const std::uint64_t length = read_u32_le(data, 8);
  if (version != 2) throw file_error(path, "unsupported GLB version " + std::to_string(version));
  if (length > data.size()) {
    throw file_error(path, "truncated GLB: header says " + std::to_string(length) +
                               " bytes, file has " + std::to_string(data.size()));
  }
  const std::uint64_t json_len = read_u32_le(data, 12);
  if (read_u32_le(data, 16) != 0x4E4F534Au) {
    throw file_error(path, "invalid GLB: first chunk is not JSON");
  }
  const std::uint64_t json_end = 20 + json_len;
  if (json_len == 0) throw file_error(path, "invalid GLB: empty JSON chunk");
  if (json_end > length) {
    throw file_error(path, "truncated GLB JSON chunk: " + std::to_string(json_len) +
                               " bytes from byte 20, the file's length is " +
                               std::to_string(length));
  }
  if (json_end < length) {
    if (json_end + 8 > length) throw file_error(path, "truncated GLB chunk header");
    const std::uint64_t bin_len = read_u32_le(data, static_cast<std::size_t>(json_end));
    if (json_end + 8 + bin_len > length) {
      throw file_error(path, "truncated GLB BIN chunk: " + std::to_string(bin_len) +
                                 " bytes from byte " + std::to_string(json_end + 8) +
                                 ", the file's length is " + std::to_string(length));
    }
  }
}

struct AccessorView {
  const unsigned char* base = nullptr;
  std::size_t stride = 0;
  std::size_t count = 0;
  int component_type = 0;
  int components = 0;
  bool normalized = false;
};

int component_size(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

AccessorView view_accessor(const std::string& path, const tinygltf::Model& model, int index,
                           const std::string& what, int expected_type) {
  const std::string where = what + " accessor " + std::to_string(index) + ": ";
  if (index < 0 || static_cast<std::size_t>(index) >= model.accessors.size()) {
    throw file_error(path, where + "no such accessor");
  }
  const tinygltf::Accessor& acc = model.accessors[static_cast<std::size_t>(index)];
  if (acc.sparse.isSparse) throw file_error(path, where + "sparse accessors are not supported");
  if (acc.type != expected_type) throw file_error(path, where + "unexpected element type");
  const int csize = component_size(acc.componentType);
  if (csize == 0) {
    throw file_error(path,
                     where + "unsupported component type " + std::to_string(acc.componentType));
  }
  if (acc.bufferView < 0 || static_cast<std::size_t>(acc.bufferView) >= model.bufferViews.size()) {
    throw file_error(path, where + "missing or invalid bufferView");
  }
  const tinygltf::BufferView& bv = model.bufferViews[static_cast<std::size_t>(acc.bufferView)];
  if (bv.buffer < 0 || static_cast<std::size_t>(bv.buffer) >= model.buffers.size()) {
    throw file_error(path, where + "bufferView has an invalid buffer");
  }
  const std::vector<unsigned char>& buf = model.buffers[static_cast<std::size_t>(bv.buffer)].data;
  if (bv.byteOffset > buf.size() || bv.byteLength > buf.size() - bv.byteOffset) {
    throw file_error(path, where + "bufferView " + std::to_string(acc.bufferView) +
                               " extends past the end of its buffer");
  }
  AccessorView v;
  v.components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(acc.type));
  v.component_type = acc.componentType;
  v.normalized = acc.normalized;
  v.count = acc.count;
  const std::size_t elem = static_cast<std::size_t>(csize) * static_cast<std::size_t>(v.components);
  v.stride = bv.byteStride != 0 ? bv.byteStride : elem;
  if (v.stride < elem) throw file_error(path, where + "byteStride smaller than an element");
  if (v.count > 0) {
    const std::size_t avail = bv.byteLength;
    const bool fits = acc.byteOffset <= avail && elem <= avail - acc.byteOffset &&
                      (v.count == 1 || (avail - acc.byteOffset - elem) / v.stride >= v.count - 1);
    if (!fits) {
      throw file_error(path, where + std::to_string(v.count) +
                                 " elements extend past the end of bufferView " +
                                 std::to_string(acc.bufferView));
    }
    v.base = buf.data() + bv.byteOffset + acc.byteOffset;
  }
  return v;
}

// An integer component in host order as a double; normalized, divided by the type's largest
// value and clamped at -1 (the glTF rule, so that the two most negative values both give -1).
template <class T>
double integer_component(const unsigned char* bytes, bool normalized) {
  T x;
  std::memcpy(&x, bytes, sizeof(x));
  const double d = x;
  return normalized ? std::max(d / static_cast<double>(std::numeric_limits<T>::max()), -1.0) : d;
}

// Component c of element i, converted to double (normalized integers mapped to [0,1] / [-1,1]).
double component(const AccessorView& v, std::size_t i, int c) {
  const int csize = component_size(v.component_type);
  std::array<unsigned char, 8> b{};
  std::memcpy(b.data(), v.base + i * v.stride + static_cast<std::size_t>(c * csize),
              static_cast<std::size_t>(csize));
  to_host_order(b.data(), static_cast<std::size_t>(csize), true);
  switch (v.component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
      return integer_component<std::int8_t>(b.data(), v.normalized);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return integer_component<std::uint8_t>(b.data(), v.normalized);
    case TINYGLTF_COMPONENT_TYPE_SHORT:
      return integer_component<std::int16_t>(b.data(), v.normalized);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return integer_component<std::uint16_t>(b.data(), v.normalized);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      return integer_component<std::uint32_t>(b.data(), v.normalized);
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float x;
      std::memcpy(&x, b.data(), sizeof(x));
      return static_cast<double>(x);
    }
    default:
      return 0.0;
  }
}

Eigen::Matrix4d node_local_matrix(const tinygltf::Node& n) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) m(r, c) = n.matrix[static_cast<std::size_t>(c * 4 + r)];
    }
    return m;
  }
  Eigen::Matrix3d rs = Eigen::Matrix3d::Identity();
  if (n.rotation.size() == 4) {
    const Eigen::Quaterniond q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
    const double norm = q.norm();
    rs = norm > 0.0 ? Eigen::Matrix3d(q.normalized().toRotationMatrix())
                    : Eigen::Matrix3d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  if (n.scale.size() == 3)
    rs = rs * Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]).asDiagonal();
  m.topLeftCorner<3, 3>() = rs;
  if (n.translation.size() == 3) {
    m.topRightCorner<3, 1>() =
        Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]);
  }
  return m;
}

// World transform of the first node that instances `mesh`, or identity if none does.
Eigen::Matrix4d mesh_world_transform(const std::string& path, const tinygltf::Model& model,
                                     int mesh) {
  const std::size_t n = model.nodes.size();
  std::vector<int> parent(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c : model.nodes[i].children) {
      if (c >= 0 && static_cast<std::size_t>(c) < n && parent[static_cast<std::size_t>(c)] < 0 &&
          static_cast<std::size_t>(c) != i) {
        parent[static_cast<std::size_t>(c)] = static_cast<int>(i);
      }
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (model.nodes[i].mesh != mesh) continue;
    Eigen::Matrix4d world = node_local_matrix(model.nodes[i]);
    int p = parent[i];
    for (std::size_t steps = 0; p >= 0; ++steps) {
      if (steps > n) throw file_error(path, "glTF node hierarchy has a cycle");
      world = node_local_matrix(model.nodes[static_cast<std::size_t>(p)]) * world;
      p = parent[static_cast<std::size_t>(p)];
    }
    if (!world.allFinite()) {
      throw file_error(path, "glTF node " + std::to_string(i) + " has an invalid transform");
    }
    return world;
  }
  return Eigen::Matrix4d::Identity();
}

std::string trim(std::string s) {
  while (!s.empty() && is_space(s.back())) s.pop_back();
  std::size_t i = 0;
  while (i < s.size() && is_space(s[i])) ++i;
  return s.substr(i);
}

// Parses glTF (JSON) or GLB with tinygltf, images skipped; errors name the file.
tinygltf::Model parse_gltf_model(const std::string& path, const std::string& data, bool binary) {
  if (data.size() >= std::numeric_limits<unsigned int>::max()) {
    throw file_error(path, "glTF file too large");
  }
  if (binary) {
    check_glb(path, data);
    check_json_depth(std::string_view(data).substr(20, read_u32_le(data, 12)), path);
  } else {
    check_json_depth(data, path);
  }
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&ignore_image, nullptr);
  std::string err;
  std::string warn;
  const std::string base_dir = fs::path(path).parent_path().string();
  bool ok = false;
  try {
    if (binary) {
      ok = loader.LoadBinaryFromMemory(&model, &err, &warn,
                                       reinterpret_cast<const unsigned char*>(data.data()),
                                       static_cast<unsigned int>(data.size()), base_dir);
    } else {
      ok = loader.LoadASCIIFromString(&model, &err, &warn, data.data(),
                                      static_cast<unsigned int>(data.size()), base_dir);
    }
  } catch (const std::exception& e) {
    throw file_error(path, std::string("invalid glTF: ") + e.what());
  }
  if (!ok) {
    err = trim(err);
    throw file_error(path, "invalid glTF: " + (err.empty() ? std::string("cannot parse") : err));
  }
  return model;
}

// The first TRIANGLES primitive of the first mesh.
const tinygltf::Primitive& first_triangles(const std::string& path, const tinygltf::Model& model) {
  if (model.meshes.empty()) throw file_error(path, "glTF file has no meshes");
  for (const tinygltf::Primitive& p : model.meshes[0].primitives) {
    if (p.mode == TINYGLTF_MODE_TRIANGLES || p.mode == -1) return p;
  }
  throw file_error(path, "first glTF mesh has no TRIANGLES primitive");
}

// The positions, placed by the world transform of the mesh's node and scaled.
void read_gltf_positions(const std::string& path, const tinygltf::Model& model,
                         const AccessorView& pos, double scale, TriMesh& mesh) {
  const Eigen::Matrix4d world = mesh_world_transform(path, model, 0);
  mesh.positions.reserve(pos.count);
  for (std::size_t i = 0; i < pos.count; ++i) {
    const Vec3 raw(component(pos, i, 0), component(pos, i, 1), component(pos, i, 2));
    if (!raw.allFinite()) {
      throw file_error(path, "vertex " + std::to_string(i) + " has a non-finite coordinate (" +
                                 fmt_vec(raw) + ")");
    }
    const Vec3 p = (world * raw.homogeneous()).head<3>();
    mesh.positions.push_back(finish_vertex(path, p, scale, i, ""));
  }
}

void read_gltf_uv(const std::string& path, const tinygltf::Model& model,
                  const tinygltf::Primitive& prim, std::size_t num_vertices, TriMesh& mesh) {
  const auto uv_it = prim.attributes.find("TEXCOORD_0");
  if (uv_it == prim.attributes.end()) return;
  const AccessorView uv =
      view_accessor(path, model, uv_it->second, "TEXCOORD_0", TINYGLTF_TYPE_VEC2);
  if (uv.count != num_vertices) {
    throw file_error(path, "TEXCOORD_0 has " + std::to_string(uv.count) +
                               " entries but POSITION has " + std::to_string(num_vertices));
  }
  mesh.uv.reserve(uv.count);
  for (std::size_t i = 0; i < uv.count; ++i)
    mesh.uv.emplace_back(component(uv, i, 0), component(uv, i, 1));
}

// The triangles of an indexed primitive.
void read_gltf_indices(const std::string& path, const tinygltf::Model& model, int indices,
                       std::size_t num_vertices, TriMesh& mesh) {
  const AccessorView idx = view_accessor(path, model, indices, "indices", TINYGLTF_TYPE_SCALAR);
  if (idx.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
      idx.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      idx.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
    throw file_error(path, "glTF indices must be unsigned integers");
  }
  if (idx.count % 3 != 0) {
    throw file_error(path,
                     "glTF index count " + std::to_string(idx.count) + " is not a multiple of 3");
  }
  check_counts(path, num_vertices, idx.count / 3);
  const AccessorView raw_idx = [&] {
    AccessorView v = idx;
    v.normalized = false;
    return v;
  }();
  mesh.triangles.reserve(idx.count / 3);
  for (std::size_t t = 0; t < idx.count / 3; ++t) {
    Tri tri{};
    for (int k = 0; k < 3; ++k) {
      const double i = component(raw_idx, 3 * t + static_cast<std::size_t>(k), 0);
      if (i >= static_cast<double>(num_vertices)) {
        throw file_error(path, "triangle " + std::to_string(t) + ": vertex index " + fmt_g9(i) +
                                   " is out of range [0, " + std::to_string(num_vertices) + ")");
      }
      tri[static_cast<std::size_t>(k)] = static_cast<int>(i);
    }
    mesh.triangles.push_back(tri);
  }
}

TriMesh load_gltf(const std::string& path, const std::string& data, bool binary, double scale) {
  const tinygltf::Model model = parse_gltf_model(path, data, binary);
  const tinygltf::Primitive& prim = first_triangles(path, model);
  const auto pos_it = prim.attributes.find("POSITION");
  if (pos_it == prim.attributes.end()) throw file_error(path, "glTF primitive has no POSITION");
  const AccessorView pos =
      view_accessor(path, model, pos_it->second, "POSITION", TINYGLTF_TYPE_VEC3);
  if (pos.count == 0) throw file_error(path, "no vertices");
  if (pos.count > kMaxInt) throw file_error(path, "too many vertices");

  TriMesh mesh;
  read_gltf_positions(path, model, pos, scale, mesh);
  read_gltf_uv(path, model, prim, pos.count, mesh);
  if (prim.indices >= 0) {
    read_gltf_indices(path, model, prim.indices, pos.count, mesh);
  } else {
    if (pos.count % 3 != 0) {
      throw file_error(path, "glTF primitive without indices has " + std::to_string(pos.count) +
                                 " vertices, not a multiple of 3");
    }
    for (std::size_t t = 0; t < pos.count / 3; ++t) {
      const int a = static_cast<int>(3 * t);
      mesh.triangles.push_back(Tri{a, a + 1, a + 2});
    }
  }
  check_not_empty(path, mesh);
  return mesh;
}

// ------------------------------------------------------------------------------------------------
// Writing

// Buffered output file that reports every failure as a sabiom::Error naming the path.
class OutFile {
 public:
  explicit OutFile(const std::string& path) : path_(path), f_(std::fopen(path.c_str(), "wb")) {
    if (f_ == nullptr) {
      throw file_error(path, "cannot open file for writing: " + errno_message(errno));
    }
    buf_.reserve(kFlushSize + 1024);
  }
  OutFile(const OutFile&) = delete;
  OutFile& operator=(const OutFile&) = delete;
  ~OutFile() {
    if (f_ != nullptr) std::fclose(f_);
  }

  std::string& buffer() { return buf_; }
  void maybe_flush() {
    if (buf_.size() >= kFlushSize) flush();
  }
  void close() {
    flush();
    std::FILE* f = f_;
    f_ = nullptr;
    if (std::fclose(f) != 0)
      throw file_error(path_, "error while writing file: " + errno_message(errno));
  }

 private:
  static constexpr std::size_t kFlushSize = 1 << 20;
  void flush() {
    if (!buf_.empty() && std::fwrite(buf_.data(), 1, buf_.size(), f_) != buf_.size()) {
      throw file_error(path_, "error while writing file: " + errno_message(errno));
    }
    buf_.clear();
  }

  const std::string& path_;
  std::FILE* f_;
  std::string buf_;
};

void check_writable_mesh(const std::string& path, const TriMesh& mesh) {
  if (!mesh.uv.empty() && mesh.uv.size() != mesh.positions.size()) {
    throw file_error(path, "cannot write mesh: " + std::to_string(mesh.uv.size()) +
                               " uv entries for " + std::to_string(mesh.positions.size()) +
                               " vertices");
  }
  const auto n = mesh.positions.size();
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int v : mesh.triangles[t]) {
      if (v < 0 || static_cast<std::size_t>(v) >= n) {
        throw file_error(path, "cannot write mesh: triangle " + std::to_string(t) +
                                   " has vertex index " + std::to_string(v) + " out of range [0, " +
                                   std::to_string(n) + ")");
      }
    }
  }
}

void append_comment_lines(std::string& out, const std::string& comment, const char* prefix) {
  if (comment.empty()) return;
  std::size_t pos = 0;
  while (pos <= comment.size()) {
    std::size_t end = comment.find('\n', pos);
    if (end == std::string::npos) end = comment.size();
    std::string_view line = std::string_view(comment).substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    out += prefix;
    out.append(line);
    out += '\n';
    pos = end + 1;
  }
}

float to_float32(double v) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (std::isnan(v)) return std::numeric_limits<float>::quiet_NaN();
  if (v > kMax) return std::numeric_limits<float>::infinity();
  if (v < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

template <class T>
void append_le(std::string& out, T value) {
  std::array<unsigned char, sizeof(T)> b{};
  std::memcpy(b.data(), &value, sizeof(T));
  to_host_order(b.data(), sizeof(T), true);
  out.append(reinterpret_cast<const char*>(b.data()), sizeof(T));
}

}  // namespace

// ------------------------------------------------------------------------------------------------

TriMesh load_mesh(const std::string& path, double scale) {
  if (!std::isfinite(scale) || scale <= 0.0) {
    throw file_error(path, "invalid scale " + fmt_g9(scale) + " (must be positive and finite)");
  }
  const std::string ext = lower_extension(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".gltf" && ext != ".glb") {
    throw file_error(path, "unknown mesh file extension " + quote_token(ext) +
                               " (expected .obj, .ply, .gltf or .glb)");
  }
  const std::string data = read_whole_file(path);
  if (data.empty()) throw file_error(path, "file is empty");
  if (ext == ".obj") return load_obj(path, data, scale);
  if (ext == ".ply") return load_ply(path, data, scale);
  return load_gltf(path, data, ext == ".glb", scale);
}

// One OBJ record: the keyword, then each coordinate at 9 significant digits.
template <class V>
void append_obj_line(std::string& b, const char* keyword, const V& values) {
  b += keyword;
  for (Eigen::Index k = 0; k < values.size(); ++k) {
    b += ' ';
    append_g9(b, values[k]);
  }
  b += '\n';
}

void write_obj(const std::string& path, const TriMesh& mesh, const std::string& comment,
               bool normals) {
  check_writable_mesh(path, mesh);
  OutFile out(path);
  std::string& b = out.buffer();
  append_comment_lines(b, comment, "# ");
  for (const Vec3& p : mesh.positions) {
    append_obj_line(b, "v", p);
    out.maybe_flush();
  }
  for (const Vec2& t : mesh.uv) {
    append_obj_line(b, "vt", t);
    out.maybe_flush();
  }
  if (normals) {
    for (Vec3 n : vertex_normals(mesh.positions, mesh.triangles)) {
      // A vertex in no (or only degenerate) triangles: +z, so that every `vn` is a unit vector.
      if (!n.allFinite() || n.squaredNorm() < 0.5) n = Vec3::UnitZ();
      append_obj_line(b, "vn", n);
      out.maybe_flush();
    }
  }
  const bool with_uv = !mesh.uv.empty();
  for (const Tri& t : mesh.triangles) {
    b += 'f';
    for (int v : t) {
      b += ' ';
      append_int(b, v + 1LL);
      if (with_uv || normals) b += '/';
      if (with_uv) append_int(b, v + 1LL);
      if (normals) {
        b += '/';
        append_int(b, v + 1LL);
      }
    }
    b += '\n';
    out.maybe_flush();
  }
  out.close();
}

void write_ply(const std::string& path, const TriMesh& mesh, bool binary,
               const std::string& comment) {
  check_writable_mesh(path, mesh);
  OutFile out(path);
  std::string& b = out.buffer();
  const bool with_uv = !mesh.uv.empty();
  b += "ply\n";
  b += binary ? "format binary_little_endian 1.0\n" : "format ascii 1.0\n";
  append_comment_lines(b, comment, "comment ");
  b += "element vertex " + std::to_string(mesh.positions.size()) + "\n";
  b += "property float x\nproperty float y\nproperty float z\n";
  if (with_uv) b += "property float u\nproperty float v\n";
  b += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  b += "property list uchar int vertex_indices\nend_header\n";
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    const Vec3& p = mesh.positions[i];
    if (binary) {
      for (int k = 0; k < 3; ++k) append_le(b, to_float32(p[k]));
      if (with_uv) {
        append_le(b, to_float32(mesh.uv[i].x()));
        append_le(b, to_float32(mesh.uv[i].y()));
      }
    } else {
      append_g9(b, p.x());
      b += ' ';
      append_g9(b, p.y());
      b += ' ';
      append_g9(b, p.z());
      if (with_uv) {
        b += ' ';
        append_g9(b, mesh.uv[i].x());
        b += ' ';
        append_g9(b, mesh.uv[i].y());
      }
      b += '\n';
    }
    out.maybe_flush();
  }
  for (const Tri& t : mesh.triangles) {
    if (binary) {
      b += static_cast<char>(3);
      for (int v : t) append_le(b, static_cast<std::int32_t>(v));
    } else {
      b += "3 ";
      append_int(b, t[0]);
      b += ' ';
      append_int(b, t[1]);
      b += ' ';
      append_int(b, t[2]);
      b += '\n';
    }
    out.maybe_flush();
  }
  out.close();
}

std::map<std::string, int> load_landmarks(const std::string& path, int num_vertices) {
  const std::string data = read_whole_file(path);
  const nlohmann::json j = parse_json_limited(data, path, "invalid JSON");
  if (!j.is_object()) {
    throw file_error(path, std::string("landmark file must be a JSON object mapping names to "
                                       "vertex indices, not ") +
                               j.type_name());
  }
  auto dump = [](const nlohmann::json& v) {
    std::string s = v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    if (s.size() > 60) s = s.substr(0, 57) + "...";
    return s;
  };
  std::map<std::string, int> out;
  for (const auto& [key, value] : j.items()) {
    if (!value.is_number_integer()) {
      throw file_error(
          path, "landmark '" + key + "': value " + dump(value) + " is not an integer vertex index");
    }
    const bool in_range =
        value.is_number_unsigned()
            ? value.get<std::uint64_t>() < static_cast<std::uint64_t>(std::max(num_vertices, 0))
            : value.get<std::int64_t>() >= 0 && value.get<std::int64_t>() < num_vertices;
    if (!in_range) {
      throw file_error(path, "landmark '" + key + "': vertex index " + dump(value) +
                                 " is out of range [0, " + std::to_string(num_vertices) + ")");
    }
    out[key] = static_cast<int>(value.get<std::int64_t>());
  }
  return out;
}

}  // namespace sabiom
