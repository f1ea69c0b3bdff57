// A small reader for the protobuf wire format: just enough to read MediaPipe's
// GeometryPipelineMetadata without the protobuf library. Bounds-checked: malformed input throws
// sabiom::Error, never reads out of range.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace sabiom::protobuf {

enum class WireType : std::uint8_t { Varint = 0, Fixed64 = 1, LengthDelimited = 2, Fixed32 = 5 };

// One field of a message. For LengthDelimited, `bytes` views the payload; for Fixed32 and
// Fixed64 and Varint, `value` holds the raw bits.
struct Field {
  std::uint32_t number = 0;
  WireType type = WireType::Varint;
  std::uint64_t value = 0;
  std::span<const std::uint8_t> bytes;

  [[nodiscard]] float as_float() const;    // Fixed32
  [[nodiscard]] double as_double() const;  // Fixed64
};

// Iterates over the fields of one message. `what` names the source in error messages.
class Reader {
 public:
  Reader(std::span<const std::uint8_t> data, std::string what);
  // Reads the next field into `out`; returns false at the end of the message.
  bool next(Field& out);
  [[nodiscard]] std::size_t offset() const { return pos_; }

 private:
  std::uint64_t varint();
  std::span<const std::uint8_t> data_;
  std::size_t pos_ = 0;
  std::string what_;
};

}  // namespace sabiom::protobuf
