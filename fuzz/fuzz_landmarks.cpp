// Fuzz target: landmark files (JSON names to vertex indices) of a 468-vertex face.
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <string>

#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = sabiom::fuzz::scratch_path("landmarks.json");
  sabiom::fuzz::write_scratch(path, data, size);
  try {
    (void)sabiom::load_landmarks(path, 468);
  } catch (const sabiom::Error&) {
  }
  return 0;
}
