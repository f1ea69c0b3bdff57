// Limits of the JSON readers (rig, expression, landmark and glTF files): internal, not installed.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <sabiom/core/error.hpp>
#include <string>
#include <string_view>

namespace sabiom {

// Files nested deeper are refused: the project's formats need fewer than ten levels, and deep
// nesting drives recursive code (printing values in messages, tinygltf's extras) off the stack.
inline constexpr int kMaxJsonDepth = 64;

// Throws file_error(source, ...) naming the byte where `text` opens its (kMaxJsonDepth + 1)th
// nested array or object. Strings are skipped; the text need not be valid JSON.
inline void check_json_depth(std::string_view text, const std::string& source) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) {
        throw file_error(source, "JSON nested deeper than " + std::to_string(kMaxJsonDepth) +
                                     " levels (at byte " + std::to_string(i) + ")");
      }
    } else if (c == ']' || c == '}') {
      if (depth > 0) --depth;
    }
  }
}

// Parses `text` within the depth limit. Every JSON error (syntax, numbers out of range such as
// 1e400) becomes file_error(source, PREFIX + ": " + the parser's message).
inline nlohmann::json parse_json_limited(const std::string& text, const std::string& source,
                                         const char* prefix) {
  check_json_depth(text, source);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw file_error(source, std::string(prefix) + ": " + e.what());
  }
}

}  // namespace sabiom
