// Fuzz target: expression files (JSON activation timelines).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/expression.hpp>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const sabiom::Expression e = sabiom::parse_expression(
        std::string(reinterpret_cast<const char*>(data), size), "fuzz.json");
    // Every track sampled before, inside and after its keys, as a timeline samples it.
    for (const sabiom::Track& track : e.tracks) {
      for (double t : {-1.0, 0.0, 0.5 * e.duration_s, e.duration_s, 1e9}) {
        (void)track.at(t, e.interpolation);
      }
    }
  } catch (const sabiom::Error&) {
  }
  return 0;
}
