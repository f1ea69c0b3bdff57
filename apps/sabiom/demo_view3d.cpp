// The 3D view of `sabiom demo`'s index.html (demo_view3d.hpp).
#include "demo_view3d.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// The modules the page imports, by the key of window.SABIOM_JS that data/viewer/view3d.js reads.
struct ThreeFile {
  const char* key;
  const char* path;  // in the npm package
};
constexpr ThreeFile kThreeFiles[] = {{"three", "build/three.module.min.js"},
                                     {"gltf", "examples/jsm/loaders/GLTFLoader.js"},
                                     {"bgu", "examples/jsm/utils/BufferGeometryUtils.js"},
                                     {"orbit", "examples/jsm/controls/OrbitControls.js"}};

std::string read_whole(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw file_error(p.string(), "cannot open");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The first file of kThreeFiles missing from `dir`; empty when it has them all.
std::string missing_three_file(const fs::path& dir) {
  std::error_code ec;
  for (const ThreeFile& f : kThreeFiles)
    if (!fs::is_regular_file(dir / f.path, ec)) return (dir / f.path).string();
  return {};
}

ThreeJs three_at(const fs::path& dir) {
  ThreeJs t{dir, "?"};
  std::ifstream in(dir / "package.json");
  const Json pkg = Json::parse(in, nullptr, false);
  if (pkg.is_object() && pkg.contains("version") && pkg["version"].is_string())
    t.version = pkg["version"].get<std::string>();
  return t;
}

std::string base64(const std::string& bytes) {
  static const char* const abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k)
      v = v << 8 | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    for (std::size_t k = 0; k < 4; ++k) out += k <= n ? abc[(v >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

// JSON for inside a <script> element: "</" would end it.
std::string script_json(const Json& j) {
  std::string s = j.dump();
  for (std::size_t p = s.find("</"); p != std::string::npos; p = s.find("</", p + 3))
    s.replace(p, 2, "<\\/");
  return s;
}

// The page's script, data_dir()/viewer/view3d.js, found as the default rig is.
std::string page_script() {
  const fs::path p = fs::path(data_dir()) / "viewer" / "view3d.js";
  std::string s = read_whole(p);
  if (s.find("</script") != std::string::npos)
    throw file_error(p.string(), "must not contain \"</script\": it goes inside a <script>");
  return s;
}

}  // namespace

std::optional<ThreeJs> find_three(const std::string& option, std::string& warning) {
  if (!option.empty()) {
    if (const std::string m = missing_three_file(option); !m.empty())
      throw file_error(m, "--three: no such file in the three.js package");
    return three_at(option);
  }
  const char* env = std::getenv("SABIOM_THREE_DIR");
  const char* home = std::getenv("HOME");
  const bool from_env = env && *env;
  const fs::path dir = from_env
                           ? fs::path(env)
                           : fs::path(home ? home : "") / ".cache/sabiom/npm/node_modules/three";
  if (const std::string m = missing_three_file(dir); !m.empty()) {
    warning = "three.js not found (" + m + (from_env ? ", from SABIOM_THREE_DIR" : "") +
              "): index.html gets no 3D view; install it with scripts/setup.sh install, or pass "
              "--three DIR";
    return std::nullopt;
  }
  return three_at(dir);
}

void write_view3d_files(const fs::path& out, const ThreeJs& three, const fs::path& glb) {
  const fs::path dir = out / "viewer";
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw file_error(dir.string(), "cannot create folder: " + ec.message());
  Json sources = Json::object();
  for (const ThreeFile& f : kThreeFiles) sources[f.key] = read_whole(three.dir / f.path);
  write_text((dir / "three-src.js").string(),
             "// three.js " + three.version +
                 " (MIT License, see three-LICENSE), copied by `sabiom demo` from the npm "
                 "package three: window.SABIOM_JS holds its build/three.module.min.js and "
                 "examples/jsm/ loaders/GLTFLoader.js, utils/BufferGeometryUtils.js and "
                 "controls/OrbitControls.js as strings.\nwindow.SABIOM_JS = " +
                 sources.dump() + ";\n");
  fs::copy_file(three.dir / "LICENSE", dir / "three-LICENSE", fs::copy_options::overwrite_existing,
                ec);
  if (ec) throw file_error((three.dir / "LICENSE").string(), "cannot copy: " + ec.message());
  write_text(
      (dir / "face-glb.js").string(),
      "// export/face.glb in base64, for the 3D view of index.html.\nwindow.SABIOM_GLB = \"" +
          base64(read_whole(glb)) + "\";\n");
}

std::string view3d_html(const std::optional<ThreeJs>& three, const Json& jaw) {
  std::string h = "<h2 id=\"view3d\">3D view</h2>\n";
  if (!three) {
    return h +
           "<p id=\"view3d-status\">The 3D view needs three.js: install it with "
           "<code>scripts/setup.sh install</code> (or pass <code>--three DIR</code>) and run the "
           "demo again.</p>\n";
  }
  h += "<p id=\"view3d-status\">Loading the 3D view&hellip;</p>\n"
       "<div class=\"view3d\"><canvas id=\"view3d-canvas\" width=\"640\" height=\"480\" "
       "hidden></canvas><div id=\"view3d-controls\"></div></div>\n"
       "<p><code>export/face.glb</code> in three.js " +
       three->version +
       ": one slider per morph target, each clip played with three.js's AnimationMixer "
       "(<code>viewer/</code> holds three.js and the .glb as scripts, so that the page works "
       "opened as a file).</p>\n"
       "<script type=\"application/json\" id=\"view3d-config\">" +
       script_json({{"jaw", jaw}}) +
       "</script>\n<script src=\"viewer/three-src.js\"></script>\n"
       "<script src=\"viewer/face-glb.js\"></script>\n<script type=\"module\">\n" +
       page_script() + "</script>\n";
  return h;
}

}  // namespace sabiom::cli
