// The trackbed command-line program (issue 7 grows it into the scenario runner).
#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"trackbed: combined DEM-FEM simulation of ballasted railway track"};
  app.set_version_flag("--version", std::string("trackbed ") + TRACKBED_VERSION);
  app.require_subcommand(0, 1);
  CLI11_PARSE(app, argc, argv);
  std::cout << "trackbed " << TRACKBED_VERSION << ": no scenario runner yet; see --help\n";
  return 0;
}
