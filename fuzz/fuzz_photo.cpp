// Fuzz target: photographs (PNG, JPEG or BMP by content, dlib's loaders through
// sabiom::load_photo, as `sabiom compare` and `sabiom fit` read them).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/core/error.hpp>
#include <string>

#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = sabiom::fuzz::scratch_path("photo");
  sabiom::fuzz::write_scratch(path, data, size);
  try {
    (void)sabiom::load_photo(path);
  } catch (const sabiom::Error&) {
  }
  return 0;
}
