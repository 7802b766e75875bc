// The trackbed command-line program: all logic lives in trackbed_app (cli.hpp).
#include "trackbed/app/cli.hpp"

int main(int argc, char** argv) { return trackbed::app::run_cli(argc, argv); }
