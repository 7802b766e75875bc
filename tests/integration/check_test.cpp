// `trackbed check` refuses what `run` would refuse (issue 18): an observation
// point outside the model, an imported mesh without the face set the model
// needs or with an inverted hex20 (named by the file's id), a CSV history
// shorter than the run, a DEM step above the stable bound, a key that does
// nothing for the kind; a Gmsh mesh is accepted; `trackbed mesh` writes its
// default; the estimates come from the templates the run uses.
#include "trackbed/app/check.hpp"
#include "run_test_support.hpp"
#include "trackbed/app/cli.hpp"
#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <trackbed/continuum/abaqus.hpp>
#include <trackbed/continuum/gmsh.hpp>
#include <trackbed/granular/material.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <vector>

using namespace trackbed::app;
using namespace trackbed::app::testing;
namespace tc = trackbed::continuum;

namespace {

std::string tiny_track() {
  return read_file(std::filesystem::path(TRACKBED_SOURCE_DIR) / "tests" / "integration" /
                   "tiny_track.toml");
}

/// The 1-based line of the first occurrence of `what` in `text`.
int line_of(const std::string& text, const std::string& what) {
  const auto p = text.find(what);
  EXPECT_NE(p, std::string::npos) << what;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(p), '\n'));
}

/// tiny_track with its mesh imported from dir/NAME (source "abaqus" or "gmsh").
std::string imported(const std::string& text, const std::string& source, const std::string& name) {
  return replace(text, "[mesh]\n",
                 fmt::format("[mesh]\nsource = \"{}\"\nfile = \"{}\"\n", source, name));
}

/// tiny_track loaded by the CSV history dir/load.csv instead of its haversine.
std::string with_csv(const std::string& text) {
  const auto from = text.find("[load.haversine]");
  const auto to = text.find("\n[", from + 1);
  EXPECT_NE(from, std::string::npos);
  EXPECT_NE(to, std::string::npos);
  return replace(text.substr(0, from) + "[load.csv]\nfile = \"load.csv\"\n" + text.substr(to + 1),
                 "type = \"haversine\"", "type = \"csv\"");
}

/// Runs the command line `args` and returns its exit code; stderr in `err`.
int cli(std::vector<std::string> args, std::string& err) {
  args.insert(args.begin(), "trackbed");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  ::testing::internal::CaptureStderr();
  const int rc = run_cli(static_cast<int>(argv.size()), argv.data());
  err = ::testing::internal::GetCapturedStderr();
  return rc;
}

}  // namespace

TEST(Check, TheTinyTrackPassesWithoutWarnings) {
  const auto dir = fresh_dir("check_ok");
  const Scenario s = write_scenario(dir, tiny_track());
  const CheckReport r = check_scenario(s);
  EXPECT_TRUE(r.errors.empty()) << ScenarioError(r.errors).what();
  EXPECT_TRUE(r.warnings.empty()) << format_warnings(r);
}

TEST(Check, RefusesAnObservationPointOutsideTheSlice) {
  const auto dir = fresh_dir("check_obs_y");
  const std::string text = replace(tiny_track(), "x = [0.2, 0.3, 0.4, 0.5, 0.6, 0.75]",
                                   "x = [0.2, 0.3, 0.4, 0.5, 0.6, 0.75]\ny = 0.5");
  const Scenario s = write_scenario(dir, text);
  const CheckReport r = check_scenario(s);
  ASSERT_EQ(r.errors.size(), 1u) << ScenarioError(r.errors).what();
  EXPECT_EQ(r.errors[0].key, "observation.y");
  EXPECT_EQ(r.errors[0].line, line_of(text, "y = 0.5"));
  EXPECT_EQ(r.errors[0].message,
            "y = 0.5 m is outside the slice 0 <= y <= geometry.slice_width = 0.12 m: all 12 "
            "observation points would lie outside the FE mesh; give 0 < y < 0.12 (0: mid-slice)");
}

TEST(Check, RefusesObservationPointsOffAnImportedMeshEveryOneAtOnce) {
  const auto dir = fresh_dir("check_obs_mesh");
  // The mesh of the tiny track, but the scenario's embankment 5 cm higher:
  // its six top points lie 5 cm above the imported mesh.
  tc::write_abaqus_inp(build_track_mesh(write_scenario(dir, tiny_track())), dir / "mesh.inp");
  const std::string text = replace(imported(tiny_track(), "abaqus", "mesh.inp"),
                                   "embankment_height = 0.1", "embankment_height = 0.15");
  const Scenario s = write_scenario(dir, text);
  const CheckReport r = check_scenario(s);
  ASSERT_EQ(r.errors.size(), 6u) << ScenarioError(r.errors).what();
  const double xs[] = {0.2, 0.3, 0.4, 0.5, 0.6, 0.75};
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(r.errors[i].key, fmt::format("observation.x[{}]", i));
    EXPECT_EQ(r.errors[i].message,
              fmt::format("observation point {} ({:g}, 0.06, 0.35) m on the embankment top lies "
                          "outside the FE mesh ({}); move observation.x[{}] onto the mesh, or make "
                          "the mesh and [geometry] agree",
                          i + 1, xs[i], (dir / "mesh.inp").string(), i));
  }
}

TEST(Check, RefusesAnImportedMeshWithoutTheFaceSetUnderTheBallast) {
  const auto dir = fresh_dir("check_faceset");
  tc::Mesh mesh = build_track_mesh(write_scenario(dir, tiny_track()));
  mesh.face_sets.erase("embankment_top");
  std::string have;
  for (const auto& [name, set] : mesh.face_sets) have += (have.empty() ? "" : ", ") + name;
  tc::write_abaqus_inp(mesh, dir / "mesh.inp");
  const std::string text = imported(tiny_track(), "abaqus", "mesh.inp");
  const Scenario s = write_scenario(dir, text);
  const CheckReport r = check_scenario(s);
  ASSERT_EQ(r.errors.size(), 1u) << ScenarioError(r.errors).what();
  EXPECT_EQ(r.errors[0].key, "mesh.file");
  EXPECT_EQ(r.errors[0].line, line_of(text, "file = \"mesh.inp\""));
  EXPECT_EQ(r.errors[0].message,
            fmt::format("mesh '{}' has no face set 'embankment_top' (it has: {}), which "
                        "ballast.shoulders = \"held\" needs as the DEM boundary under the ballast; "
                        "add it (a *SURFACE of the embankment's top faces) or use mesh.source = "
                        "\"generated\"",
                        (dir / "mesh.inp").string(), have));
}

TEST(Check, RefusesAnInvertedHex20NamedByItsIdInTheDeck) {
  const auto dir = fresh_dir("check_inverted");
  tc::Mesh mesh = build_track_mesh(write_scenario(dir, tiny_track()));
  // The deck numbers its elements from 101: element index 2 is 103 there.
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    mesh.element_ids.push_back(static_cast<std::int64_t>(101 + e));
  auto& c = mesh.elements[2];
  for (int k = 0; k < 4; ++k) std::swap(c[k], c[k + 4]);
  for (int k = 8; k < 12; ++k) std::swap(c[k], c[k + 4]);
  tc::write_abaqus_inp(mesh, dir / "mesh.inp");
  const Scenario s = write_scenario(dir, imported(tiny_track(), "abaqus", "mesh.inp"));
  const CheckReport r = check_scenario(s);
  ASSERT_EQ(r.errors.size(), 1u) << ScenarioError(r.errors).what();
  EXPECT_EQ(r.errors[0].key, "mesh.file");
  const std::string& m = r.errors[0].message;
  const std::string head =
      fmt::format("mesh '{}': Model: element 103 is inverted: Jacobian determinant -",
                  (dir / "mesh.inp").string());
  EXPECT_EQ(m.substr(0, head.size()), head) << m;
  EXPECT_TRUE(m.ends_with("check its node order (mesh.hpp) and coordinates")) << m;
}

// A C3D20R deck names the 2x2x2 rule: the track model runs it so only when
// mesh.integration says "reduced" (it used to integrate it 3x3x3 silently).
TEST(Check, AnAbaqusDecksElementTypeMustAgreeWithTheGaussRule) {
  const auto dir = fresh_dir("check_c3d20r");
  const tc::Mesh mesh = build_track_mesh(write_scenario(dir, tiny_track()));
  tc::AbaqusWriteOptions wo;
  wo.element_type = "C3D20R";
  tc::write_abaqus_inp(mesh, dir / "mesh.inp", wo);
  std::ifstream in(dir / "mesh.inp");
  const std::string deck((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const int line = line_of(deck, "*ELEMENT");
  const std::string text = imported(tiny_track(), "abaqus", "mesh.inp");
  const CheckReport r = check_scenario(write_scenario(dir, text));
  ASSERT_EQ(r.errors.size(), 1u) << ScenarioError(r.errors).what();
  EXPECT_EQ(r.errors[0].key, "mesh.file");
  EXPECT_EQ(r.errors[0].message,
            fmt::format("{}:{}: elements of type C3D20R (2x2x2 Gauss points), but "
                        "mesh.integration = \"full\" asks for C3D20; set mesh.integration = "
                        "\"reduced\" or declare the elements TYPE=C3D20",
                        (dir / "mesh.inp").string(), line));
  const std::string reduced = replace(text, "[mesh]\n", "[mesh]\nintegration = \"reduced\"\n");
  const Scenario sr = write_scenario(dir, reduced);
  const CheckReport rr = check_scenario(sr);
  EXPECT_TRUE(rr.errors.empty()) << ScenarioError(rr.errors).what();
  EXPECT_EQ(track_integration(sr), tc::Integration::Reduced);
  // ... and a C3D20 deck is refused under "reduced".
  tc::write_abaqus_inp(mesh, dir / "mesh.inp");
  const CheckReport rf = check_scenario(write_scenario(dir, reduced));
  ASSERT_EQ(rf.errors.size(), 1u) << ScenarioError(rf.errors).what();
  EXPECT_NE(rf.errors[0].message.find("elements of type C3D20 (3x3x3 Gauss points), but "
                                      "mesh.integration = \"reduced\" asks for C3D20R"),
            std::string::npos)
      << rf.errors[0].message;
  EXPECT_EQ(track_integration(write_scenario(dir, tiny_track())), tc::Integration::Full);
}

TEST(Check, AcceptsAGmshMeshForTheTrackModel) {
  const auto dir = fresh_dir("check_gmsh");
  const tc::Mesh mesh = build_track_mesh(write_scenario(dir, tiny_track()));
  tc::write_gmsh_msh(mesh, dir / "mesh.msh");
  const Scenario s = write_scenario(dir, imported(tiny_track(), "gmsh", "mesh.msh"));
  const CheckReport r = check_scenario(s);
  EXPECT_TRUE(r.errors.empty()) << ScenarioError(r.errors).what();
  const tc::Mesh back = build_track_mesh(s);
  EXPECT_EQ(back.elements, mesh.elements);
  EXPECT_EQ(back.face_sets, mesh.face_sets);
}

TEST(Check, RefusesACsvHistoryShorterThanTheRun) {
  const auto dir = fresh_dir("check_csv");
  std::ofstream(dir / "load.csv") << "time,force\n0,0\n0.05,1000\n0.1,0\n";
  const std::string text = with_csv(tiny_track());
  const Scenario s = write_scenario(dir, text);
  const CheckReport r = check_scenario(s);
  ASSERT_EQ(r.errors.size(), 1u) << ScenarioError(r.errors).what();
  EXPECT_EQ(r.errors[0].key, "load.csv.file");
  EXPECT_EQ(r.errors[0].message,
            fmt::format("'{}' covers 0 .. 0.1 s but the run needs 0 .. 0.2 s (2 cycle(s) x the "
                        "period 0.1 s); with load.csv.beyond = \"error\" it would stop at t = 0.1 "
                        "s. Extend the table, set load.csv.beyond = \"hold\" or \"repeat\", or run "
                        "fewer cycles (time.cycles)",
                        (dir / "load.csv").string()));
  // One cycle fits.
  const Scenario one = write_scenario(dir, replace(text, "cycles = 2", "cycles = 1"));
  EXPECT_TRUE(check_scenario(one).errors.empty());
}

TEST(Check, RefusesADemStepAboveTheStableBoundAndWarnsAboveAlpha) {
  const auto dir = fresh_dir("check_dem_dt");
  const std::string base = example("sphere_impact");
  const Scenario probe = write_scenario(dir, base);
  // eq. (7) for the example's smallest sphere.
  double r_min = INFINITY;
  std::string mat;
  for (const auto& sphere : probe.dem.spheres) {
    const double r = sphere.radius;
    if (r < r_min) {
      r_min = r;
      mat = sphere.material;
    }
  }
  const Material& m = probe.material(mat);
  trackbed::granular::Material gm;
  gm.density = m.density;
  gm.youngs_modulus = m.young_modulus;
  gm.poisson_ratio = m.poisson_ratio;
  const double t_max = trackbed::granular::rayleigh_time_step(gm, r_min);
  const std::string bound = fmt::format(
      "the stable bound t_max = {:.4g} s of eq. (7) (material '{}', smallest radius {:g} m)", t_max,
      mat, r_min);

  const Scenario s = write_scenario(dir, replace(base, "dem_dt_factor = 0.2", "dt = 5.0e-4"));
  const CheckReport r = check_scenario(s);
  ASSERT_EQ(r.errors.size(), 1u) << ScenarioError(r.errors).what();
  EXPECT_EQ(r.errors[0].key, "time.dt");
  EXPECT_EQ(r.errors[0].message,
            fmt::format("0.0005 s is {:.3g}x {}: the explicit DEM would blow up. Give time.dt <= "
                        "{:.4g} s (time.dem_dt_factor 0.2 x t_max), or 0 for eq. (7)-(8)",
                        5e-4 / t_max, bound, 0.2 * t_max));

  const double half = 0.5 * t_max;
  const Scenario w =
      write_scenario(dir, replace(base, "dem_dt_factor = 0.2", fmt::format("dt = {:.17g}", half)));
  const CheckReport rw = check_scenario(w);
  EXPECT_TRUE(rw.errors.empty()) << ScenarioError(rw.errors).what();
  ASSERT_EQ(rw.warnings.size(), 1u);
  EXPECT_EQ(rw.warnings[0].message,
            fmt::format("{:g} s is {:.3g} of {}, above time.dem_dt_factor = 0.2: dense packs need "
                        "0.2; give time.dt <= {:.4g} s, or 0 for eq. (7)-(8)",
                        half, 0.5, bound, 0.2 * t_max));
}

TEST(Check, WarnsAboutAKeyThatDoesNothingForTheKind) {
  const auto dir = fresh_dir("check_ignored");
  const std::string text = replace(tiny_track(), "cycles = 2", "cycles = 2\ndt = 1.0e-5");
  const Scenario s = write_scenario(dir, text);
  const CheckReport r = check_scenario(s);
  EXPECT_TRUE(r.errors.empty()) << ScenarioError(r.errors).what();
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_EQ(format_warnings(r),
            fmt::format("warning: {}:{}:6: key 'time.dt': does nothing for scenario.kind = "
                        "\"track\" (its DEM step is time.dem_dt_factor x t_max of eq. (7)-(8) and "
                        "its FE step time.fe_dem_ratio DEM steps); remove it\n",
                        (dir / "scenario.toml").string(), line_of(text, "dt = 1.0e-5")));
}

TEST(Check, CommandSaysEveryProblemAtOnceAndFails) {
  const auto dir = fresh_dir("check_cli");
  std::ofstream(dir / "load.csv") << "time,force\n0,0\n0.1,0\n";
  const std::string text = replace(
      replace(with_csv(tiny_track()), "cycles = 2", "cycles = 2\ndt = 1.0e-5"),
      "x = [0.2, 0.3, 0.4, 0.5, 0.6, 0.75]", "x = [0.2, 0.3, 0.4, 0.5, 0.6, 0.75]\ny = 0.5");
  std::ofstream(dir / "scenario.toml") << text;
  std::string err;
  EXPECT_EQ(cli({"check", (dir / "scenario.toml").string()}, err), kRunFailed);
  EXPECT_NE(err.find("warning: "), std::string::npos) << err;
  EXPECT_NE(err.find("key 'time.dt': does nothing for scenario.kind = \"track\""),
            std::string::npos)
      << err;
  EXPECT_NE(err.find("trackbed: the scenario was refused:\n"), std::string::npos) << err;
  EXPECT_NE(err.find("key 'load.csv.file': '"), std::string::npos) << err;
  EXPECT_NE(err.find("key 'observation.y': y = 0.5 m is outside the slice"), std::string::npos)
      << err;
  // `run` refuses the same before it starts (no output folder made).
  EXPECT_EQ(cli({"run", (dir / "scenario.toml").string(), "--out", (dir / "out").string()}, err),
            kRunFailed);
  EXPECT_NE(err.find("key 'observation.y'"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

TEST(Check, MeshCommandWritesItsDefault) {
  const auto dir = fresh_dir("check_mesh_cmd");
  std::ofstream(dir / "scenario.toml") << tiny_track();
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir);
  std::string err;
  const int rc = cli({"mesh", "scenario.toml"}, err);
  std::filesystem::current_path(cwd);
  EXPECT_EQ(rc, 0) << err;
  EXPECT_TRUE(std::filesystem::exists(dir / "mesh.vtu"));
  EXPECT_EQ(cli({"mesh", (dir / "scenario.toml").string(), "--out", (dir / "m.msh").string()}, err),
            0)
      << err;
  EXPECT_EQ(cli({"mesh", (dir / "scenario.toml").string(), "--out", (dir / "m.stl").string()}, err),
            kRunFailed);
  EXPECT_NE(err.find("trackbed mesh --out '" + (dir / "m.stl").string() +
                     "': the extension names the format; give a .vtu (ParaView, the default), "
                     ".inp (Abaqus/CalculiX, mesh.source = \"abaqus\") or .msh (Gmsh 4.1, "
                     "mesh.source = \"gmsh\") file"),
            std::string::npos)
      << err;
}

TEST(Check, EstimatesComeFromTheTemplatesTheRunUses) {
  const auto dir = fresh_dir("check_estimates");
  const Scenario s = write_scenario(dir, tiny_track());
  const auto lib = generate_track_templates(s);
  double r_min = INFINITY, volume = 0.0;
  for (const auto& sh : lib.shapes) {
    volume += sh.volume / static_cast<double>(lib.shapes.size());
    for (double r : sh.radius) r_min = std::min(r_min, r);
  }
  const Material& m = s.material("ballast");
  trackbed::granular::Material gm;
  gm.density = m.density;
  gm.youngs_modulus = m.young_modulus;
  gm.poisson_ratio = m.poisson_ratio;
  const double dt = 0.2 * trackbed::granular::rayleigh_time_step(gm, r_min);
  const std::string text = describe_scenario(s);
  EXPECT_NE(text.find(fmt::format("{} clump templates of {:.2f} spheres on average (mean stone "
                                  "{:.4g} m^3, smallest sphere radius {:.4g} m)",
                                  lib.shapes.size(), lib.mean_spheres(), volume, r_min)),
            std::string::npos)
      << text;
  EXPECT_NE(text.find(fmt::format("DEM step: {:.4g} s (eq. 7-8 with R_min {:.4g} m)", dt, r_min)),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("estimated wall time per thread-equivalent: the pour and settle (unless "
                      "cached): at most "),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("each load cycle "), std::string::npos) << text;
}

// `trackbed run` started by mpiexec as several processes refuses before it
// writes anything: each would run the whole serial model into the same folder
// (issue 22: the app does not decompose yet). One process under a launcher, or
// none, runs.
TEST(Check, RunUnderAnMpiLauncherOfSeveralProcessesIsRefused) {
  const auto dir = fresh_dir("check_mpiexec");
  std::ofstream(dir / "scenario.toml") << tiny_track();
  std::string err;
  ASSERT_EQ(::setenv("OMPI_COMM_WORLD_SIZE", "2", 1), 0);
  ASSERT_EQ(::setenv("OMPI_COMM_WORLD_RANK", "0", 1), 0);
  EXPECT_EQ(mpi_launch_size(), 2);
  const int rc =
      cli({"run", (dir / "scenario.toml").string(), "--out", (dir / "out").string()}, err);
  ::unsetenv("OMPI_COMM_WORLD_SIZE");
  ::unsetenv("OMPI_COMM_WORLD_RANK");
  EXPECT_EQ(rc, kRunFailed);
  EXPECT_NE(err.find("started by an MPI launcher as 2 processes"), std::string::npos) << err;
  EXPECT_NE(err.find("run it without mpiexec"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
  ASSERT_EQ(::setenv("PMI_SIZE", "1", 1), 0);
  EXPECT_EQ(mpi_launch_size(), 1);
  ::unsetenv("PMI_SIZE");
  EXPECT_EQ(mpi_launch_size(), 1);
}
