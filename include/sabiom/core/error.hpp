// Errors a user can cause (bad files, parameters, command lines). Programming errors assert.
#pragma once

#include <stdexcept>
#include <string>

namespace sabiom {

// A user-facing error: the message names the file (or option), the field and the value.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Builds "FILE: what" (or just "what" when file is empty).
[[nodiscard]] Error file_error(const std::string& file, const std::string& what);

}  // namespace sabiom
