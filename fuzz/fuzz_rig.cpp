// Fuzz target: rig files (JSON).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/rig.hpp>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)sabiom::parse_rig_spec(std::string(reinterpret_cast<const char*>(data), size),
                                 "fuzz.json");
  } catch (const sabiom::Error&) {
  }
  return 0;
}
