// Fuzz target: the protobuf reader, through MediaPipe's GeometryPipelineMetadata (the default
// face's source).
// Any exception other than sabiom::Error, and every sanitizer report, is a finding.
#include <cstddef>
#include <cstdint>
#include <sabiom/core/error.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <span>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)sabiom::mediapipe::parse_geometry_metadata(std::span<const std::uint8_t>(data, size),
                                                     "fuzz.binarypb");
  } catch (const sabiom::Error&) {
  }
  return 0;
}
