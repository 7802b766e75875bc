#pragma once
/// \file
/// The `trackbed` command line (CLI11): run, check, clumps, mesh, schema.

namespace trackbed::app {

/// Parses the command line and runs the chosen subcommand; returns the exit
/// status (0 success, 1 refused input or failed run, 2 blow-up, 130 interrupted).
int run_cli(int argc, char** argv);

}  // namespace trackbed::app
