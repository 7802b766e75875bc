#pragma once
/// \file
/// OpenMP's wait policy for the program: passive by default. With the runtime's
/// default (libgomp: spin 300,000 times before sleeping) or OMP_WAIT_POLICY=ACTIVE,
/// a thread that waits at a barrier spins; on a box whose cores other processes
/// also use, the spinning threads take the cores from the ones with work, and the
/// loaded stage ran ~100x slower (issue 20). Passive waiting sleeps at once.

#include <string>

namespace trackbed::app {

/// Makes the OpenMP runtime wait passively when the user has not set
/// OMP_WAIT_POLICY; a user's own setting is kept as it is. libgomp reads its
/// environment once, in its load-time constructor, before main() runs (and before
/// an executable's .preinit_array could set it: the C library installs `environ`
/// only after that), so a setenv() in main() comes too late: this function sets
/// OMP_WAIT_POLICY=PASSIVE and re-executes the program (/proc/self/exe, same
/// arguments and process id), whose runtime then starts passive. Call it first in
/// main(), before any OpenMP call; `argv` is main()'s. Returns only if no re-exec
/// was needed, or if it failed (the run then goes on with the runtime's default,
/// and wait_policy_description() says why).
void choose_passive_wait_policy(char** argv);

/// One line for the run log: the policy in force and where it comes from, e.g.
/// "PASSIVE (trackbed's default; OMP_WAIT_POLICY=ACTIVE to spin)" or "ACTIVE (from
/// OMP_WAIT_POLICY)".
[[nodiscard]] std::string wait_policy_description();

}  // namespace trackbed::app
