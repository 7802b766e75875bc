#pragma once
/// \file
/// Library version of trackbed.

namespace trackbed {
/// Version of the trackbed libraries, "MAJOR.MINOR.PATCH".
const char* version() noexcept;
}  // namespace trackbed
