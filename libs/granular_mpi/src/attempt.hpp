// Private to trackbed::granular_mpi: a rank's local work run so that what it throws
// becomes a message to agree on with the other ranks (SlabEngine::agree), instead of
// leaving them waiting in the next collective call.
#pragma once

#include <exception>
#include <optional>
#include <string>

namespace trackbed::granular_mpi::detail {

// Runs f; returns the message of what it threw (nothing if it returned).
template <class F>
std::optional<std::string> attempt(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return std::string(e.what());
  } catch (...) {
    return std::string("an exception not derived from std::exception");
  }
  return std::nullopt;
}

}  // namespace trackbed::granular_mpi::detail
