// Fuzz target: the viewer's scripts (sabiom view --script FILE).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/render/view_script.hpp>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const sabiom::ViewScript s = sabiom::parse_view_script(
        std::string(reinterpret_cast<const char*>(data), size), "fuzz.txt");
    for (const sabiom::ViewScriptStep& step : s.steps) (void)s.where(step);
  } catch (const sabiom::Error&) {
  }
  return 0;
}
