// The trackbed command-line program: all logic lives in trackbed_app (cli.hpp).
#include "trackbed/app/cli.hpp"
#include "trackbed/app/wait_policy.hpp"

int main(int argc, char** argv) {
  // First, before any OpenMP call: may re-execute the program (wait_policy.hpp).
  trackbed::app::choose_passive_wait_policy(argv);
  return trackbed::app::run_cli(argc, argv);
}
