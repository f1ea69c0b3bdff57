// Fuzz target: PNG images (libpng through sabiom::decode_png, as photographs are read).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/render/image.hpp>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)sabiom::decode_png(std::vector<std::uint8_t>(data, data + size), "fuzz.png");
  } catch (const sabiom::Error&) {
  }
  return 0;
}
