// The coupled model over ranks (coupling_mpi/slab_coupled_model.hpp) against the serial
// CoupledModel on the smallest coupled case of tests/coupling (coupled_model_test.cpp):
// a 2 x 2 x 1 hex20 block (0.25 x 0.25 x 0.1 m, bottom fixed) and three spheres dropped
// onto it, 7 DEM steps per FE step. The spheres lie in different slabs (cut along x), so
// on 2 and 3 ranks the FE's load is the sum of several ranks' shares; the FE runs on
// rank 0 only (the other ranks build none). Run on 1, 2 and 3 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "trackbed/continuum/face_set_surface.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/coupling/coupled_model.hpp"
#include "trackbed/coupling/subdomains.hpp"
#include "trackbed/coupling_mpi/slab_coupled_model.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace {

namespace cn = trackbed::continuum;
namespace gr = trackbed::granular;
namespace cp = trackbed::coupling;
namespace cm = trackbed::coupling_mpi;
namespace gm = trackbed::granular_mpi;

constexpr double kR = 0.0175;  // sphere radius [m]
constexpr double kG = 9.81;    // [m/s^2]
constexpr double kE = 5e7;     // block E [Pa]
constexpr double kNu = 0.3;    // block nu [-]

// The block of tests/coupling/coupled_model_test.cpp.
struct Block {
  std::unique_ptr<cn::Model> model;
  std::unique_ptr<cn::Newmark> solver;
  Block() {
    cn::BoxMeshSpec spec;
    spec.lengths = Eigen::Vector3d(0.25, 0.25, 0.1);
    spec.nx = spec.ny = 2;
    spec.nz = 1;
    spec.origin = Eigen::Vector3d(0.0, 0.0, -0.1);
    model = std::make_unique<cn::Model>(
        cn::make_box_mesh(spec), std::vector<cn::Region>{{cn::LinearElastic{kE, kNu}, 2000.0}});
    model->fix_node_set("z_min", {true, true, true});
    cn::DynamicOptions opt;
    opt.damping.mass = 300.0;
    solver = std::make_unique<cn::Newmark>(*model, opt);  // end-of-step load sampling
    solver->initialize(0.0);
  }
};

// The decomposed model's FE side: the block, its coupled face set and its subdomain,
// on rank 0 only (null on the other ranks).
struct RankZeroFe {
  std::unique_ptr<Block> block;
  std::unique_ptr<cn::FaceSetSurface> surface;
  std::unique_ptr<cp::NewmarkSubdomain> fe;
  explicit RankZeroFe(int rank) {
    if (rank != 0) return;
    block = std::make_unique<Block>();
    surface = std::make_unique<cn::FaceSetSurface>(*block->solver, "z_max");
    fe = std::make_unique<cp::NewmarkSubdomain>(*block->solver);
  }
};

// Its three spheres (the same calls on a serial Engine and a SlabEngine), here all three
// touching the faces at the start (the original lifts two by 2 and 4 mm, which they do
// not fall within the run), so that each rank's share of the load is not zero.
template <class E>
void add_stones(E& e) {
  e.add_material(gr::Material{});
  e.add_template(gr::ClumpTemplate::sphere(kR, 2545.0, 0));
  for (int k = 0; k < 3; ++k)
    e.add_clump(0, {.position = Eigen::Vector3d(0.05 + 0.07 * k, 0.11, kR)});
}

gr::EngineSettings settings() {
  gr::EngineSettings s;
  s.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  s.threads = 1;
  return s;
}

// After 40 FE steps (280 DEM steps, 0.02 s: the spheres land, bounce and press on the
// faces) the decomposed run equals the serial one to rounding: the FE's load differs
// only by the order in which the ranks' shares of the nodal forces are added, so the
// sphere centres agree to 1e-12 m, the FE displacements to 1e-9 of their largest, the
// interface forces handed to the FE to 1e-9 of their size (a sphere's contacts missing
// or doubled for one window would change the handed force by a whole sphere's share,
// about a third of it).
TEST(SlabCoupledModel, TinyCoupledCaseEqualsTheSerialRun) {
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  // Serial reference (on every rank).
  Block ref_block;
  gr::Engine ref_engine(settings());
  add_stones(ref_engine);
  cp::CoupledModelOptions o;
  o.substeps = 7;
  cp::CoupledModel ref(ref_engine, *ref_block.solver, "z_max", o);
  // Decomposed: the FE on rank 0 only.
  const RankZeroFe zero(rank);
  gm::SlabEngine dec(MPI_COMM_WORLD, settings());
  add_stones(dec);
  cm::SlabCoupledModel m(dec, zero.fe.get(), zero.surface.get(), {kE, kNu},
                         cp::FeLoadSampling::Trapezoidal, o);
  EXPECT_EQ(m.surface_material(), ref.surface_material());
  double worst_force = 0.0, largest_force = 0.0;
  for (int k = 0; k < 40; ++k) {
    const auto& a = ref.step();
    const auto& b = m.step();
    ASSERT_EQ(a.time, b.time) << "step " << k;
    worst_force = std::max(worst_force, (a.applied.force - b.applied.force).norm());
    largest_force = std::max(largest_force, a.applied.force.norm());
  }
  EXPECT_EQ(m.time(), ref.time());
  // The interface work totals: the ranks' drivers' running totals summed over the ranks
  // equal the serial driver's to rounding (each rank's own total is only its spheres'
  // share: on 2 and 3 ranks a third to two thirds off).
  const double wd = ref.driver().interface_work_dem(), wf = ref.driver().interface_work_fe();
  EXPECT_GT(std::abs(wd), 0.0);
  EXPECT_GT(std::abs(wf), 0.0);
  EXPECT_LT(std::abs(m.interface_work_dem() - wd), 1e-9 * std::abs(wd));
  EXPECT_LT(std::abs(m.interface_work_fe() - wf), 1e-9 * std::abs(wf));
  double share = m.driver().interface_work_dem(), shares = 0.0;
  MPI_Allreduce(&share, &shares, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_LT(std::abs(shares - m.interface_work_dem()), 1e-9 * std::abs(wd));
  // The spheres.
  const auto md = dec.gather_motion();
  double dx = 0.0;
  for (std::size_t g = 0; g < md.size(); ++g)
    dx = std::max(dx, (md[g].position - ref_engine.clump_positions()[g]).norm());
  EXPECT_LT(dx, 1e-12);
  EXPECT_LT(worst_force, 1e-9 * largest_force);
  EXPECT_GT(largest_force, 0.5 * 3 * 4.0 / 3.0 * M_PI * kR * kR * kR * 2545.0 * kG)
      << "the spheres do not press on the block: the test is vacuous";
  // Not vacuous: the spheres are owned by more than one rank where there are several.
  std::vector<int> owners(dec.owners().begin(), dec.owners().end());
  std::sort(owners.begin(), owners.end());
  const auto distinct = std::unique(owners.begin(), owners.end()) - owners.begin();
  EXPECT_EQ(distinct, std::min(ranks, 3));
  // The FE (rank 0).
  double du = 0.0, umax = 0.0;
  if (rank == 0) {
    const auto& ur = ref_block.solver->displacement();
    const auto& ud = zero.block->solver->displacement();
    du = (ur - ud).lpNorm<Eigen::Infinity>();
    umax = ur.lpNorm<Eigen::Infinity>();
    EXPECT_LT(du, 1e-9 * umax);
    EXPECT_GT(umax, 0.0);
  }
  if (rank == 0)
    std::printf(
        "[ coupled  ] %d ranks, 40 FE steps: max |dx| = %.2e m (spheres), |du| = %.2e "
        "of max |u| = %.2e m, handed force off by %.2e of %.3f N; interface work DEM "
        "%.6e J (off by %.2e of it), FE %.6e J (off by %.2e), rank 0's own share %.6e J\n",
        ranks, dx, umax > 0 ? du / umax : 0.0, umax,
        largest_force > 0 ? worst_force / largest_force : 0.0, largest_force, wd,
        std::abs(m.interface_work_dem() - wd) / std::abs(wd), wf,
        std::abs(m.interface_work_fe() - wf) / std::abs(wf), m.driver().interface_work_dem());
}

// Saved after 20 FE steps (the engine's checkpoint with every rank's interface, the
// drivers, and rank 0's FE solver after them in the same stream) and resumed into a
// freshly built model on the same ranks, the run's last 20 steps are the straight run's
// bit for bit: every sphere's state, the FE displacements and velocities, the handed
// force, the time and the interface work totals.
TEST(SlabCoupledModel, ResumedOnTheSameRanksContinuesBitForBit) {
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  cp::CoupledModelOptions o;
  o.substeps = 7;
  struct Run {
    RankZeroFe zero;
    std::unique_ptr<gm::SlabEngine> engine;
    std::unique_ptr<cm::SlabCoupledModel> model;
  };
  auto make = [&](int r) {
    Run run{RankZeroFe(r), nullptr, nullptr};
    run.engine = std::make_unique<gm::SlabEngine>(MPI_COMM_WORLD, settings());
    add_stones(*run.engine);
    run.model = std::make_unique<cm::SlabCoupledModel>(
        *run.engine, run.zero.fe.get(), run.zero.surface.get(), cp::SurfaceElasticity{kE, kNu},
        cp::FeLoadSampling::Trapezoidal, o);
    return run;
  };
  Run a = make(rank);
  for (int k = 0; k < 20; ++k) a.model->step();
  std::stringstream state(std::ios::in | std::ios::out | std::ios::binary);
  const double t_saved = a.model->time();
  a.model->save(state);
  if (rank == 0) a.zero.block->solver->write(state);
  Eigen::Vector3d fa = Eigen::Vector3d::Zero();
  for (int k = 0; k < 20; ++k) fa = a.model->step().applied.force;

  Run b = make(rank);
  b.model->load(state);
  if (rank == 0) b.zero.block->solver->read(state);
  EXPECT_EQ(b.model->time(), t_saved);
  Eigen::Vector3d fb = Eigen::Vector3d::Zero();
  for (int k = 0; k < 20; ++k) fb = b.model->step().applied.force;

  EXPECT_EQ(a.model->time(), b.model->time());
  EXPECT_EQ(a.model->step_count(), b.model->step_count());
  EXPECT_EQ(fa, fb);
  EXPECT_GT(fa.norm(), 0.0);
  EXPECT_EQ(a.model->interface_work_dem(), b.model->interface_work_dem());
  EXPECT_EQ(a.model->interface_work_fe(), b.model->interface_work_fe());
  const auto ma = a.engine->gather_motion(), mb = b.engine->gather_motion();
  ASSERT_EQ(ma.size(), mb.size());
  for (std::size_t g = 0; g < ma.size(); ++g) {
    EXPECT_EQ(ma[g].position, mb[g].position) << "sphere " << g;
    EXPECT_EQ(ma[g].velocity, mb[g].velocity) << "sphere " << g;
    EXPECT_EQ(ma[g].angular_velocity, mb[g].angular_velocity) << "sphere " << g;
    EXPECT_EQ(ma[g].force, mb[g].force) << "sphere " << g;
  }
  if (rank == 0) {
    const Eigen::VectorXd &ua = a.zero.block->solver->displacement(),
                          &ub = b.zero.block->solver->displacement();
    ASSERT_EQ(ua.size(), ub.size());
    EXPECT_EQ(
        std::memcmp(ua.data(), ub.data(), sizeof(double) * static_cast<std::size_t>(ua.size())), 0);
    const Eigen::VectorXd &va = a.zero.block->solver->velocity(),
                          &vb = b.zero.block->solver->velocity();
    EXPECT_EQ(
        std::memcmp(va.data(), vb.data(), sizeof(double) * static_cast<std::size_t>(va.size())), 0);
    EXPECT_GT(ua.lpNorm<Eigen::Infinity>(), 0.0);
    std::printf("[ coupled  ] %d ranks: saved after 20 FE steps, resumed: last 20 bit for bit\n",
                ranks);
  }
}

// Resumed on another rank count, the coupled state is refused on every rank, naming both
// counts (each rank's interface holds its own spheres' share of the hand-off).
TEST(SlabCoupledModel, RefusesAStateOfAnotherRankCount) {
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  if (ranks == 1) GTEST_SKIP() << "needs 2 or more ranks";
  cp::CoupledModelOptions o;
  o.substeps = 7;
  // Saved on rank 0 alone.
  std::string bytes;
  MPI_Comm solo = MPI_COMM_NULL;
  MPI_Comm_split(MPI_COMM_WORLD, rank == 0 ? 0 : MPI_UNDEFINED, 0, &solo);
  if (rank == 0) {
    Block block;
    cn::FaceSetSurface surface(*block.solver, "z_max");
    cp::NewmarkSubdomain fe(*block.solver);
    gm::SlabEngine e(solo, settings());
    add_stones(e);
    cm::SlabCoupledModel m(e, &fe, &surface, {kE, kNu}, cp::FeLoadSampling::Trapezoidal, o);
    m.step();
    std::ostringstream out(std::ios::binary);
    m.save(out);
    bytes = out.str();
    MPI_Comm_free(&solo);
  }
  const RankZeroFe zero(rank);
  gm::SlabEngine e(MPI_COMM_WORLD, settings());
  add_stones(e);
  cm::SlabCoupledModel m(e, zero.fe.get(), zero.surface.get(), {kE, kNu},
                         cp::FeLoadSampling::Trapezoidal, o);
  std::istringstream in(bytes, std::ios::binary);
  try {
    m.load(in);
    ADD_FAILURE() << "a state of 1 rank was taken on " << ranks;
  } catch (const std::runtime_error& err) {
    EXPECT_NE(std::string(err.what()).find("saved on 1 ranks, this run has"), std::string::npos)
        << err.what();
  }
}

// The automatic K (substeps = 0) over ranks is the serial CoupledModel's: the stiffest
// sphere-face contact over every rank's spheres. The smallest sphere (0.6 kR: the
// shortest Hertz duration, t_c ~ R) lies in the last slab, so on 2 and 3 ranks rank 0
// does not hold it and must take it from its owner; a rank's own stiffest (the larger
// spheres') would give another K.
TEST(SlabCoupledModel, AutomaticSubstepsEqualTheSerialModels) {
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  auto stones = [](auto& e) {
    e.add_material(gr::Material{});
    e.add_template(gr::ClumpTemplate::sphere(kR, 2545.0, 0));
    e.add_template(gr::ClumpTemplate::sphere(0.6 * kR, 2545.0, 0));
    e.add_clump(0, {.position = Eigen::Vector3d(0.05, 0.11, kR)});
    e.add_clump(0, {.position = Eigen::Vector3d(0.12, 0.11, kR)});
    e.add_clump(1, {.position = Eigen::Vector3d(0.20, 0.11, 0.6 * kR)});
  };
  Block ref_block;
  gr::Engine ref_engine(settings());
  stones(ref_engine);
  cp::CoupledModelOptions o;  // substeps = 0: automatic
  cp::CoupledModel ref(ref_engine, *ref_block.solver, "z_max", o);
  ref.start();
  const RankZeroFe zero(rank);
  gm::SlabEngine dec(MPI_COMM_WORLD, settings());
  stones(dec);
  cm::SlabCoupledModel m(dec, zero.fe.get(), zero.surface.get(), {kE, kNu},
                         cp::FeLoadSampling::Trapezoidal, o);
  m.start();
  const auto& a = ref.driver().options();
  const auto& b = m.driver().options();
  EXPECT_EQ(b.substeps, a.substeps);
  EXPECT_EQ(b.contact.sphere_radius, 0.6 * kR);
  EXPECT_EQ(b.contact.sphere_radius, a.contact.sphere_radius);
  EXPECT_EQ(b.contact.sphere_mass, a.contact.sphere_mass);
  EXPECT_EQ(b.contact.face_youngs_modulus, kE);
  EXPECT_EQ(cp::hertz_contact_duration(b.contact), cp::hertz_contact_duration(a.contact));
  // Not vacuous: the large spheres allow a larger K than the small one.
  cp::InterfaceContact large = a.contact;
  large.sphere_radius = kR;
  large.sphere_mass = 4.0 / 3.0 * M_PI * kR * kR * kR * 2545.0;
  const int k_large =
      cp::substep_limit(large, a.dem_time_step, ref.interface().motion(), o.energy_tolerance)
          .max_substeps;
  EXPECT_GT(k_large, a.substeps);
  if (ranks > 1) {
    EXPECT_EQ(dec.owners()[2], ranks - 1);
  }
  if (rank == 0)
    std::printf("[ auto K   ] %d ranks: K = %d (serial %d; the large spheres alone %d)\n", ranks,
                b.substeps, a.substeps, k_large);
}

}  // namespace
