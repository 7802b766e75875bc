// The CalculiX side-by-side case (issue 4): the reference substructure mesh of
// DESIGN.md §6 (1,280 hex20, 6,677 nodes), both blocks linear elastic, the
// reference roller boundary conditions and a uniform pressure on the
// embankment top. Two kernels are timed:
//   CalculixCase_LinearStatic  model set-up + assembly + CHOLMOD factorisation + solve
//   CalculixCase_NewmarkStep   one linear Newmark step (average acceleration)
//                              with the reused factorisation
// benchmarks/peers/run_calculix_compare.sh times CalculiX 2.20 on the same
// case (decks written by these benchmarks) and compares displacements.
//
// Environment:
//   TRACKBED_BENCH_SMOKE=1            a coarse mesh so that the ctest smoke run takes seconds
//   TRACKBED_CALCULIX_CASE_DIR=<dir>  also write there: static.inp, dynamic_<n>.inp (the
//                                     CalculiX decks), ours_static_u.txt and
//                                     ours_dynamic_u.txt (our displacements, node id ux uy uz)
#include "trackbed/continuum/abaqus.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <fmt/os.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace tc = trackbed::continuum;

namespace {

// Case data (DESIGN.md §6 moduli; densities from the unit weights, g = 9.81 m/s^2).
constexpr double kFoundationE = 300e6, kEmbankmentE = 25e6, kPoisson = 0.3;
constexpr double kFoundationRho = 27e3 / 9.81, kEmbankmentRho = 20e3 / 9.81;
constexpr double kPressure = 50e3;  // [Pa] on the embankment crest
constexpr double kDt = 1e-3;        // [s] Newmark step of the dynamic case
// Dynamic increments of the two CalculiX runs; their time difference divided
// by the increment difference is CalculiX's cost per increment.
constexpr int kDynamicShort = 5, kDynamicLong = 25;
// The pressure ramps linearly from zero over the first kRampSteps steps, then
// stays: starting from rest under zero load, both codes begin with a0 = 0. (A
// load that jumps at t = 0 makes CalculiX's first increment differ from the
// Newmark rule started with M a0 = f(0) by 2.6 % of the peak, decaying to
// 0.3 % after 25 steps; with the ramp the two agree to CalculiX's 7 printed
// digits.)
constexpr int kRampSteps = 5;
constexpr double kRampTime = kRampSteps * kDt;

bool smoke() { return std::getenv("TRACKBED_BENCH_SMOKE") != nullptr; }

const char* case_dir() { return std::getenv("TRACKBED_CALCULIX_CASE_DIR"); }

tc::Mesh case_mesh() {
  tc::TrackSubstructureSpec spec;  // default: the reference 1,280 / 6,677 mesh
  if (smoke()) {
    spec.nx_side = 1;
    spec.nx_embankment = 4;
    spec.ny = 1;
    spec.nz_foundation = 2;
    spec.nz_embankment = 1;
  }
  return tc::make_track_substructure_mesh(spec);
}

tc::Model case_model(const tc::Mesh& mesh) {
  std::vector<tc::Region> regions(2);
  regions[0] = {tc::LinearElastic{kFoundationE, kPoisson}, kFoundationRho};
  regions[1] = {tc::LinearElastic{kEmbankmentE, kPoisson}, kEmbankmentRho};
  tc::Model model(mesh, regions);
  // DESIGN.md §4: x faces fixed in x, y faces in y, bottom in z.
  model.fix_node_set("x_min", {true, false, false});
  model.fix_node_set("x_max", {true, false, false});
  model.fix_node_set("y_min", {false, true, false});
  model.fix_node_set("y_max", {false, true, false});
  model.fix_node_set("bottom", {false, false, true});
  return model;
}

// Load factor of the dynamic case at time t [s].
double ramp(double t) { return std::min(t / kRampTime, 1.0); }

Eigen::VectorXd case_load(const tc::Model& model) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(model.face_set("embankment_top"), kPressure, f);
  return f;
}

// The same case as a CalculiX deck: the mesh by write_abaqus_inp, then
// materials, sections, boundary conditions and one step.
void write_deck(const tc::Mesh& mesh, const std::filesystem::path& path, int dynamic_increments) {
  std::ofstream out(path);
  tc::write_abaqus_inp(mesh, out);
  out << fmt::format(
      "*NSET, NSET=NALLNODES, GENERATE\n1, {}, 1\n"
      "*MATERIAL, NAME=FOUNDATION_MAT\n*ELASTIC\n{}, {}\n*DENSITY\n{}\n"
      "*MATERIAL, NAME=EMBANKMENT_MAT\n*ELASTIC\n{}, {}\n*DENSITY\n{}\n"
      "*SOLID SECTION, ELSET=foundation, MATERIAL=FOUNDATION_MAT\n"
      "*SOLID SECTION, ELSET=embankment, MATERIAL=EMBANKMENT_MAT\n"
      "*BOUNDARY\nx_min, 1, 1\nx_max, 1, 1\ny_min, 2, 2\ny_max, 2, 2\nbottom, 3, 3\n",
      mesh.nodes.size(), kFoundationE, kPoisson, kFoundationRho, kEmbankmentE, kPoisson,
      kEmbankmentRho);
  if (dynamic_increments == 0) {
    out << "*STEP\n*STATIC\n*DLOAD\n";
  } else {
    // The ramp of kRampSteps steps (see kRampSteps); ALPHA=0 makes CalculiX's
    // alpha method plain Newmark average acceleration (beta = 1/4, gamma =
    // 1/2), as ours; DIRECT keeps the increment fixed at kDt.
    out << fmt::format("*AMPLITUDE, NAME=RAMP\n0., 0., {}, 1., 1000., 1.\n", kRampTime)
        << fmt::format("*STEP, INC={}\n*DYNAMIC, DIRECT, ALPHA=0.\n{}, {}\n",
                       dynamic_increments + 10, kDt, kDt * dynamic_increments)
        << "*DLOAD, AMPLITUDE=RAMP\n";
  }
  for (const auto& f : mesh.face_sets.at("embankment_top"))
    out << fmt::format("{}, P{}, {}\n", f.element + 1, f.face + 1, kPressure);
  // Printed once, at the end of the step (printing 6,677 nodes every
  // increment would add output time to CalculiX's increments).
  out << fmt::format("*NODE PRINT, NSET=NALLNODES, FREQUENCY={}\nU\n*END STEP\n",
                     std::max(dynamic_increments, 1));
}

void write_displacements(const Eigen::VectorXd& u, const std::filesystem::path& path) {
  auto out = fmt::output_file(path.string());
  for (Eigen::Index n = 0; n < u.size() / 3; ++n)
    out.print("{} {:.17g} {:.17g} {:.17g}\n", n + 1, u[3 * n], u[3 * n + 1], u[3 * n + 2]);
}

void CalculixCase_LinearStatic(benchmark::State& state) {
  const tc::Mesh mesh = case_mesh();
  Eigen::VectorXd u;
  for (auto _ : state) {
    tc::Model model = case_model(mesh);  // pattern, colouring, mass
    const Eigen::VectorXd f = case_load(model);
    u = tc::solve_linear_static(model, f);  // assembly, factorisation, solve
    benchmark::DoNotOptimize(u.data());
  }
  state.counters["dofs"] = static_cast<double>(3 * mesh.nodes.size());
  state.counters["elements"] = static_cast<double>(mesh.elements.size());
  if (const char* dir = case_dir()) {
    write_deck(mesh, std::filesystem::path(dir) / "static.inp", 0);
    write_displacements(u, std::filesystem::path(dir) / "ours_static_u.txt");
  }
}
BENCHMARK(CalculixCase_LinearStatic)->Unit(benchmark::kMillisecond);

void CalculixCase_NewmarkStep(benchmark::State& state) {
  const tc::Mesh mesh = case_mesh();
  tc::Model model = case_model(mesh);
  const Eigen::VectorXd f = case_load(model);
  tc::Newmark newmark(model);
  newmark.set_load([&f](double t, Eigen::VectorXd& out) { out = ramp(t) * f; });
  newmark.initialize(0.0);
  newmark.step(kDt);  // the one factorisation, reused by every timed step
  const long factorizations = newmark.factorizations();
  for (auto _ : state) {
    newmark.step(kDt);
    benchmark::DoNotOptimize(newmark.displacement().data());
  }
  if (newmark.factorizations() != factorizations)
    state.SkipWithError("the Newmark step refactorised: the factorisation was not reused");
  state.counters["steps_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  if (const char* dir = case_dir()) {
    // The comparison run: kDynamicLong steps from rest, as in the CalculiX deck.
    const std::filesystem::path d(dir);
    write_deck(mesh, d / fmt::format("dynamic_{}.inp", kDynamicShort), kDynamicShort);
    write_deck(mesh, d / fmt::format("dynamic_{}.inp", kDynamicLong), kDynamicLong);
    tc::Model fresh = case_model(mesh);
    tc::Newmark run(fresh);
    run.set_load([&f](double t, Eigen::VectorXd& out) { out = ramp(t) * f; });
    run.initialize(0.0);
    for (int i = 0; i < kDynamicLong; ++i) run.step(kDt);
    write_displacements(run.displacement(), d / "ours_dynamic_u.txt");
  }
}
BENCHMARK(CalculixCase_NewmarkStep)->Unit(benchmark::kMillisecond);

}  // namespace
