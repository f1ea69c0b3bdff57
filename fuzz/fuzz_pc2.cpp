// Fuzz target: PC2 point caches (sabiom::read_pc2).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <string>

#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = sabiom::fuzz::scratch_path("cache.pc2");
  sabiom::fuzz::write_scratch(path, data, size);
  try {
    (void)sabiom::read_pc2(path);
  } catch (const sabiom::Error&) {
  }
  return 0;
}
