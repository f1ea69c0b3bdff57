// Helpers of the fuzz targets: the readers that take a path get the input as a file.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <sabiom/core/error.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/tissue/face.hpp>
#include <stdexcept>
#include <string>

namespace sabiom::fuzz {

// A file of this process in /dev/shm (memory) when there is one, else in the temporary folder:
// one per name, rewritten for every input.
inline std::string scratch_path(const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::is_directory("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
  return (dir / ("sabiom-fuzz-" + std::to_string(::getpid()) + "-" + name)).string();
}

// Writes `size` bytes to `path` (aborts when it cannot: the harness, not the reader, failed).
inline void write_scratch(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr || (size > 0 && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
    std::perror(path.c_str());
    std::abort();
  }
}

// Reads `size` bytes as the face file `name` (its extension picks the reader) as the command line
// reads --face FILE, with a landmark file for faces of other topology than MediaPipe's (vertex 0
// exists in any); a sabiom::Error is the expected answer to a bad file.
inline int fuzz_face(const std::uint8_t* data, std::size_t size, const std::string& name) {
  static const std::string landmarks = [] {
    const std::string p = scratch_path("landmarks.json");
    const std::string text = R"({"forehead": 0})";
    write_scratch(p, reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
    return p;
  }();
  const std::string path = scratch_path(name);
  write_scratch(path, data, size);
  try {
    (void)load_face(path, landmarks);
  } catch (const Error&) {
  }
  return 0;
}

}  // namespace sabiom::fuzz
