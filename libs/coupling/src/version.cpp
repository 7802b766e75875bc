#include "trackbed/coupling/version.hpp"

namespace trackbed {
const char* version() noexcept { return "0.1.0"; }
}  // namespace trackbed
