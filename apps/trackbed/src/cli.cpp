#include "trackbed/app/cli.hpp"

#include "trackbed/app/check.hpp"
#include "trackbed/app/runner.hpp"
#include "trackbed/app/scenario.hpp"

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <iostream>
#include <string>

namespace trackbed::app {

int run_clumps_command(int count, int spheres, std::uint64_t seed, const std::string& out);
int run_mesh_command(const std::string& scenario, const std::string& out);

int run_cli(int argc, char** argv) {
  CLI::App app{"trackbed: combined DEM-FEM simulation of ballasted railway track"};
  app.set_version_flag("--version", std::string("trackbed ") + TRACKBED_VERSION);
  app.require_subcommand(1);

  RunOptions run_opts;
  std::string run_file;
  std::string out_dir;
  auto* run = app.add_subcommand("run", "run a scenario file");
  run->add_option("scenario", run_file, "scenario TOML file")->required()->check(CLI::ExistingFile);
  run->add_option("--threads", run_opts.threads, "OpenMP threads (default: all)")
      ->check(CLI::Range(1, 1024));
  run->add_option("--out", out_dir, "results folder (default: out/<scenario name>)");
  run->add_flag("--resume", run_opts.resume, "continue from the last checkpoint in --out");
  run->add_flag(
      "--no-figures", [&](std::int64_t) { run_opts.figures = false; }, "skip the PNG figures");
  run->add_option("--cache", run_opts.cache_dir,
                  "cache folder of the templates and settled packs (default: <out>/cache)");
  run->add_option("--stop-at", run_opts.stop_at_time,
                  "stop with a checkpoint at this simulated time [s] (testing restarts)");

  std::string check_file;
  auto* check = app.add_subcommand("check", "validate a scenario and print the resolved model");
  check->add_option("scenario", check_file, "scenario TOML file")->required();

  auto* schema = app.add_subcommand("schema", "print the scenario key reference (Markdown)");

  int clump_count = 10, clump_spheres = 6;
  std::uint64_t clump_seed = 1;
  std::string clump_out = "clumps";
  auto* clumps = app.add_subcommand("clumps", "generate ballast clump templates alone");
  clumps->add_option("--count", clump_count, "number of templates")->check(CLI::Range(1, 100000));
  clumps->add_option("--spheres", clump_spheres, "target spheres per clump")
      ->check(CLI::Range(1, 200));
  clumps->add_option("--seed", clump_seed, "random seed");
  clumps->add_option("--out", clump_out, "output folder (templates + ParaView files)");

  std::string mesh_file, mesh_out = "mesh.vtu";
  auto* mesh = app.add_subcommand("mesh", "generate the FE mesh of a scenario alone");
  mesh->add_option("scenario", mesh_file, "scenario TOML file (its [geometry] and [mesh])")
      ->required();
  mesh->add_option("--out", mesh_out,
                   "output file by its extension: .vtu (ParaView, default mesh.vtu), .inp "
                   "(Abaqus/CalculiX) or .msh (Gmsh 4.1)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  try {
    if (*schema) {
      std::cout << scenario_reference_markdown();
      return 0;
    }
    if (*check) {
      const Scenario s = load_scenario(check_file);
      const CheckReport report = check_scenario(s);
      std::cerr << format_warnings(report);
      if (!report.errors.empty()) throw ScenarioError(report.errors);
      std::cout << describe_scenario(s);
      return 0;
    }
    if (*clumps) return run_clumps_command(clump_count, clump_spheres, clump_seed, clump_out);
    if (*mesh) return run_mesh_command(mesh_file, mesh_out);
    if (*run) {
      if (const int n = mpi_launch_size(); n > 1) {
        // Every rank would print it: rank 0 alone does (OpenMPI names it).
        const char* rank = std::getenv("OMPI_COMM_WORLD_RANK");
        if (!rank || std::string(rank) == "0")
          std::cerr << "trackbed: error: `trackbed run` was started by an MPI launcher as " << n
                    << " processes, but the app runs its model on one process (the DEM over "
                       "MPI ranks is the library trackbed::granular_mpi, not yet the app; "
                       "docs/notes/mpi.md); run it without mpiexec, with --threads for the "
                       "cores\n";
        return kRunFailed;
      }
      const Scenario s = load_scenario(run_file);
      // What `check` refuses, `run` refuses before it starts; its warnings go
      // to the console (and are not silent).
      const CheckReport report = check_scenario(s);
      std::cerr << format_warnings(report);
      if (!report.errors.empty()) throw ScenarioError(report.errors);
      run_opts.out_dir =
          out_dir.empty() ? std::filesystem::path("out") / s.name : std::filesystem::path(out_dir);
      RunSummary summary;
      return run_scenario(s, run_opts, summary);
    }
  } catch (const ScenarioError& e) {
    std::cerr << "trackbed: the scenario was refused:\n" << e.what() << "\n";
    return kRunFailed;
  } catch (const std::exception& e) {
    std::cerr << "trackbed: error: " << e.what() << "\n";
    return kRunFailed;
  }
  return 0;
}

}  // namespace trackbed::app
