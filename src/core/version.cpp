#include <sabiom/core/version.hpp>

namespace sabiom {

const char* version() { return SABIOM_VERSION; }

}  // namespace sabiom
