// OpenMP's wait policy: passive unless the user sets OMP_WAIT_POLICY (wait_policy.hpp).
#include "trackbed/app/wait_policy.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace trackbed::app {

namespace {

// Set in the environment of the re-executed program only: there OMP_WAIT_POLICY
// is the program's choice, not the user's.
constexpr const char* kChosenMark = "TRACKBED_CHOSE_OMP_WAIT_POLICY";

// Why the passive default could not be applied ("" if it was, or was not needed).
std::string& reexec_failure() {
  static std::string why;
  return why;
}

bool chosen_by_program() {
  static const bool chosen = std::getenv(kChosenMark) != nullptr;
  return chosen;
}

}  // namespace

void choose_passive_wait_policy(char** argv) {
  if (chosen_by_program()) {
    // The re-executed program: children (the figure script) need not see the mark.
    unsetenv(kChosenMark);
    return;
  }
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;  // the user's own setting
  setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
  setenv(kChosenMark, "1", 1);
  execv("/proc/self/exe", argv);
  // Only on failure: go on with the runtime's default, and say so in the run log.
  const int err = errno;
  unsetenv("OMP_WAIT_POLICY");
  unsetenv(kChosenMark);
  reexec_failure() = fmt::format("re-executing /proc/self/exe failed: {}", std::strerror(err));
}

std::string wait_policy_description() {
  if (!reexec_failure().empty()) {
    return fmt::format(
        "the OpenMP runtime's default (OMP_WAIT_POLICY not set; trackbed's passive default "
        "could not be applied: {}). On a busy box set OMP_WAIT_POLICY=PASSIVE",
        reexec_failure());
  }
  const char* given = std::getenv("OMP_WAIT_POLICY");
  if (given == nullptr)
    return "the OpenMP runtime's default (OMP_WAIT_POLICY not set; on a busy box set "
           "OMP_WAIT_POLICY=PASSIVE)";
  if (chosen_by_program())
    return fmt::format(
        "{} (trackbed's default, as OMP_WAIT_POLICY was not set; set "
        "OMP_WAIT_POLICY=ACTIVE to let waiting threads spin on idle cores)",
        given);
  return fmt::format("{} (from OMP_WAIT_POLICY)", given);
}

}  // namespace trackbed::app
