#include <sabiom/core/error.hpp>

namespace sabiom {

Error file_error(const std::string& file, const std::string& what) {
  if (file.empty()) return Error(what);
  std::string message;
  message.reserve(file.size() + 2 + what.size());
  message.append(file).append(": ").append(what);
  return Error(message);
}

}  // namespace sabiom
