#pragma once

namespace sabiom {

// The library's version, "MAJOR.MINOR.PATCH": the project() version of CMakeLists.txt.
[[nodiscard]] const char* version();

}  // namespace sabiom
