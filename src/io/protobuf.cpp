#include <cstring>
#include <sabiom/core/error.hpp>
#include <sabiom/io/protobuf.hpp>

namespace sabiom::protobuf {

float Field::as_float() const {
  const auto bits = static_cast<std::uint32_t>(value);
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

double Field::as_double() const {
  double d;
  std::memcpy(&d, &value, sizeof d);
  return d;
}

Reader::Reader(std::span<const std::uint8_t> data, std::string what)
    : data_(data), what_(std::move(what)) {}

std::uint64_t Reader::varint() {
  std::uint64_t result = 0;
  for (int shift = 0; shift < 64; shift += 7) {
    if (pos_ >= data_.size()) {
      throw file_error(what_, "truncated protobuf varint at byte " + std::to_string(pos_));
    }
    const std::uint8_t b = data_[pos_++];
    result |= static_cast<std::uint64_t>(b & 0x7f) << shift;
    if ((b & 0x80) == 0) return result;
  }
  throw file_error(what_,
                   "malformed protobuf varint (over 10 bytes) at byte " + std::to_string(pos_));
}

bool Reader::next(Field& out) {
  if (pos_ >= data_.size()) return false;
  const std::size_t start = pos_;
  const std::uint64_t key = varint();
  const auto type = static_cast<std::uint32_t>(key & 7);
  const std::uint64_t number = key >> 3;
  if (number == 0 || number > 0x1fffffff) {
    throw file_error(what_, "invalid protobuf field number " + std::to_string(number) +
                                " at byte " + std::to_string(start));
  }
  out.number = static_cast<std::uint32_t>(number);
  out.bytes = {};
  out.value = 0;
  auto need = [&](std::uint64_t n) {
    if (n > data_.size() - pos_) {
      throw file_error(what_, "truncated protobuf field " + std::to_string(number) + " at byte " +
                                  std::to_string(start) + ": needs " + std::to_string(n) +
                                  " bytes, " + std::to_string(data_.size() - pos_) + " left");
    }
  };
  switch (type) {
    case 0:
      out.type = WireType::Varint;
      out.value = varint();
      break;
    case 1:
      out.type = WireType::Fixed64;
      need(8);
      std::memcpy(&out.value, data_.data() + pos_, 8);  // little endian host (x86-64)
      pos_ += 8;
      break;
    case 2: {
      out.type = WireType::LengthDelimited;
      const std::uint64_t len = varint();
      need(len);
      out.bytes = data_.subspan(pos_, static_cast<std::size_t>(len));
      pos_ += static_cast<std::size_t>(len);
      break;
    }
    case 5: {
      out.type = WireType::Fixed32;
      need(4);
      std::uint32_t v;
      std::memcpy(&v, data_.data() + pos_, 4);
      out.value = v;
      pos_ += 4;
      break;
    }
    default:
      throw file_error(what_, "unsupported protobuf wire type " + std::to_string(type) +
                                  " at byte " + std::to_string(start));
  }
  return true;
}

}  // namespace sabiom::protobuf
