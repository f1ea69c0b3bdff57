// The 3D view of `sabiom demo`'s index.html: three.js (the npm package scripts/setup.sh installs)
// and the .glb copied next to the page as classic scripts, and the page's script
// (data/viewer/view3d.js) inlined, so that the view works from file:// and from a static server.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace sabiom::cli {

// The npm package `three`: its folder and version.
struct ThreeJs {
  std::filesystem::path dir;
  std::string version;
};

// three.js from `option` (--three; an error names the missing file), else $SABIOM_THREE_DIR, else
// $HOME/.cache/sabiom/npm/node_modules/three. Nothing where neither of the last two has it; then
// `warning` says where it looked.
[[nodiscard]] std::optional<ThreeJs> find_three(const std::string& option, std::string& warning);

// OUT/viewer/three-src.js (the modules the view imports, as strings), three-LICENSE and
// face-glb.js (`glb` in base64).
void write_view3d_files(const std::filesystem::path& out, const ThreeJs& three,
                        const std::filesystem::path& glb);

// The page's "3D view" section. `jaw`: the jaw opening per unit weight of each morph target that
// opens it (it moves the lower teeth). Without three.js the section says how to get it.
[[nodiscard]] std::string view3d_html(const std::optional<ThreeJs>& three,
                                      const nlohmann::json& jaw);

}  // namespace sabiom::cli
