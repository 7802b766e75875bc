// Clump packs on FE blocks (issue 6): a settled pack's weight reaches the FE
// support; a sleeper on a clump bed over a very stiff FE block settles like the
// same bed on a rigid plane; a coupled run saved and restored continues
// bit-identically.
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>
#include <vector>

#include "trackbed/continuum/face_set_surface.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/coupling/fe_surface_boundary.hpp"
#include "trackbed/coupling/subcycling.hpp"
#include "trackbed/coupling/subdomains.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

namespace {

namespace cn = trackbed::continuum;
namespace gr = trackbed::granular;
namespace cp = trackbed::coupling;

/// Subcycling options with a given ratio K and DEM step dt [s].
cp::SubcyclingOptions fixed_ratio(int substeps, double dt) {
  cp::SubcyclingOptions o;
  o.substeps = substeps;
  o.dem_time_step = dt;
  return o;
}

constexpr double kG = 9.81;
constexpr double kR = 0.0175;    // ballast sphere radius [m] (DESIGN.md §3.1)
constexpr double kRho = 2545.0;  // [kg/m^3]
// Stone stiffness softened 10x against DESIGN.md §6 (5e9 Pa) for a 3x longer
// time step: the statics asserted here do not depend on E.
constexpr double kStoneE = 5e8;

/// An asymmetric three-sphere stone (it cannot roll away), principal frame.
gr::ClumpTemplate three_sphere_stone() {
  const double r = kR;
  const double m = 2.6 * 4.0 / 3.0 * std::numbers::pi * r * r * r * kRho;
  return gr::ClumpTemplate::from_principal(
      {Eigen::Vector3d(0.8 * r, -0.3 * r, 0), Eigen::Vector3d(-0.8 * r, -0.3 * r, 0),
       Eigen::Vector3d(0, 0.6 * r, 0)},
      {r, r, 0.8 * r}, m, Eigen::Vector3d(0.9, 1.2, 1.9) * m * r * r * 0.4);
}

gr::Material stone() {
  gr::Material m;
  m.density = kRho;
  m.youngs_modulus = kStoneE;
  m.poisson_ratio = 0.22;
  m.friction = 0.5;
  m.restitution = 0.5;
  return m;
}

/// A stone of a bed: where it lies and how it is turned.
struct BedStone {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               ///< [m]
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< principal -> world
};
using Bed = std::vector<BedStone>;

/// A box of side lengths `box` (x, y) above z = 0.
struct Box {
  double lx = 0.4, ly = 0.4;
};

gr::EngineSettings dem_settings(double local_damping) {
  gr::EngineSettings s;
  s.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  s.local_damping = local_damping;
  s.threads = 1;
  return s;
}

/// Engine materials: 0 stone, 1 floor (plane or FE face), 2 frictionless wall.
void add_materials(gr::Engine& e, const gr::Material& floor) {
  e.add_material(stone());
  e.add_material(floor);
  gr::Material wall = stone();
  wall.friction = 0.0;
  e.add_material(wall);
  e.add_template(three_sphere_stone());
}

void add_side_walls(gr::Engine& e, const Box& b) {
  e.add_boundary(
      std::make_shared<gr::PlaneWall>("x0", Eigen::Vector3d(0, 0, 0), Eigen::Vector3d::UnitX(), 2));
  e.add_boundary(std::make_shared<gr::PlaneWall>("x1", Eigen::Vector3d(b.lx, 0, 0),
                                                 -Eigen::Vector3d::UnitX(), 2));
  e.add_boundary(
      std::make_shared<gr::PlaneWall>("y0", Eigen::Vector3d(0, 0, 0), Eigen::Vector3d::UnitY(), 2));
  e.add_boundary(std::make_shared<gr::PlaneWall>("y1", Eigen::Vector3d(0, b.ly, 0),
                                                 -Eigen::Vector3d::UnitY(), 2));
}

double kinetic_energy(const gr::Engine& e) {
  const auto en = e.energies();
  return en.kinetic_translational + en.kinetic_rotational;
}

/// Pours `count` stones (seeded lattice with jitter and random orientations)
/// into the box on a rigid plane of material `floor` with Cundall damping
/// until they are at rest. Returns the settled clump states.
Bed settle_bed(unsigned seed, int count, const Box& b, const gr::Material& floor) {
  gr::Engine e(dem_settings(0.3));
  add_materials(e, floor);
  e.add_boundary(std::make_shared<gr::PlaneWall>("floor", Eigen::Vector3d(0, 0, 0),
                                                 Eigen::Vector3d::UnitZ(), 1));
  add_side_walls(e, b);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double pitch = 3.8 * kR;  // > the stone's bounding diameter 3.6 kR
  const int nx = static_cast<int>(b.lx / pitch), ny = static_cast<int>(b.ly / pitch);
  for (int k = 0; k < count; ++k) {
    const int i = k % nx, j = (k / nx) % ny, l = k / (nx * ny);
    gr::ClumpInit init;
    init.position =
        Eigen::Vector3d((i + 0.5) * b.lx / nx + 0.05 * kR * u(rng),
                        (j + 0.5) * b.ly / ny + 0.05 * kR * u(rng), 1.9 * kR + l * pitch);
    init.orientation =
        Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized());
    e.add_clump(0, init);
  }
  e.set_time_step(e.estimate_time_step());
  for (int chunk = 0; chunk < 700 && !(e.time() > 0.3 && kinetic_energy(e) < 1e-6); ++chunk) {
    e.step(100);
  }
  Bed out;
  for (int c = 0; c < count; ++c) {
    const auto st = e.clump_state(c);
    out.push_back({st.position, st.orientation});
  }
  return out;
}

void add_bed(gr::Engine& e, const Bed& bed) {
  for (const auto& c : bed) {
    gr::ClumpInit init;
    init.position = c.position;
    init.orientation = c.orientation;
    e.add_clump(0, init);
  }
}

/// A linear elastic hex20 block under the box, top at z = 0, bottom fixed.
struct FeBlock {
  std::unique_ptr<cn::Model> model;
  std::unique_ptr<cn::Newmark> solver;
  std::unique_ptr<cn::FaceSetSurface> surface;
  std::vector<std::int32_t> bottom;

  FeBlock(const Box& b, int n, double e, double rayleigh_mass) {
    cn::BoxMeshSpec spec;
    spec.lengths = Eigen::Vector3d(b.lx, b.ly, 0.1);
    spec.nx = n;
    spec.ny = n;
    spec.nz = 2;
    spec.origin = Eigen::Vector3d(0.0, 0.0, -0.1);
    cn::Mesh mesh = cn::make_box_mesh(spec);
    bottom = mesh.node_sets.at("z_min");
    model = std::make_unique<cn::Model>(
        std::move(mesh), std::vector<cn::Region>{{cn::LinearElastic{e, 0.3}, 2000.0}});
    model->fix_node_set("z_min", {true, true, true});
    cn::DynamicOptions opt;
    opt.damping.mass = rayleigh_mass;
    // A little stiffness-proportional damping quiets the block's high modes,
    // which the average-acceleration rule keeps ringing under stone impacts.
    opt.damping.stiffness = 1e-4;
    solver = std::make_unique<cn::Newmark>(*model, opt);
    solver->initialize(0.0);
    surface = std::make_unique<cn::FaceSetSurface>(*solver, "z_max");
  }

  /// Vertical support reaction at the fixed bottom [N] (static part K0 u).
  [[nodiscard]] double support_reaction_z() const {
    const Eigen::VectorXd f = model->elastic_stiffness() * solver->displacement();
    double r = 0.0;
    for (const auto node : bottom) r += f[3 * node + 2];
    return r;
  }
};

/// A coupled model: the bed on an FE block, side walls, optionally a sleeper.
struct Coupled {
  gr::Engine engine{dem_settings(0.0)};
  FeBlock block;
  std::shared_ptr<cp::FeSurfaceBoundary> iface;
  std::unique_ptr<cp::GranularSubdomain> dem_side;
  std::unique_ptr<cp::NewmarkSubdomain> fe_side;
  std::unique_ptr<cp::SubcyclingDriver> driver;

  Coupled(const Bed& bed, const Box& b, double block_e, const gr::Material& face,
          bool epoch_gap_filter = true, double margin = 0.0)
      : block(b, 4, block_e, 300.0) {
    add_materials(engine, face);
    cp::FeSurfaceBoundaryOptions bo;
    bo.material = 1;
    bo.epoch_gap_filter = epoch_gap_filter;
    bo.margin = margin;
    iface = std::make_shared<cp::FeSurfaceBoundary>(*block.surface, bo);
    engine.add_boundary(iface);
    add_side_walls(engine, b);
    add_bed(engine, bed);
  }
  void start() {
    const double dt = engine.estimate_time_step();
    engine.set_time_step(dt);
    dem_side = std::make_unique<cp::GranularSubdomain>(engine);
    fe_side = std::make_unique<cp::NewmarkSubdomain>(*block.solver);
    driver =
        std::make_unique<cp::SubcyclingDriver>(*dem_side, *fe_side, *iface, fixed_ratio(40, dt));
  }
};

double pack_weight(const gr::Engine& e) {
  double m = 0.0;
  for (std::size_t c = 0; c < e.clump_count(); ++c) m += e.clump_state(static_cast<int>(c)).mass;
  return m * kG;
}

// A few hundred clumps at rest on an elastic FE block: the FE load handed over
// by the interface and the block's support reaction both equal the pack's
// weight within 1% (the side walls are frictionless, so they carry nothing
// vertical).
TEST(CoupledPack, SlowSettledClumpsOnFeBlockReactionEqualsWeight) {
  const Box box;
  gr::Material face = stone();
  face.youngs_modulus = 5e7;
  face.poisson_ratio = 0.3;
  const auto bed = settle_bed(7, 240, box, face);
  Coupled m(bed, box, 5e7, face);
  m.start();
  const double w = pack_weight(m.engine);
  ASSERT_GT(w, 100.0);
  // The pack settles on in the coupled model until it is at rest.
  const double at_rest = 1e-5 * w * kR;  // [J]: ~1 mm/s rms
  do {
    m.driver->run_until(m.driver->time() + 0.02);
  } while (m.driver->time() < 1.0 && kinetic_energy(m.engine) > at_rest);
  double load = 0.0, reaction = 0.0;
  int n = 0;
  const double t_end = m.driver->time() + 0.03;
  while (m.driver->time() < t_end) {
    load += -m.driver->step().applied.force.z();
    reaction += m.block.support_reaction_z();
    ++n;
  }
  EXPECT_LT(kinetic_energy(m.engine), at_rest) << "the pack is not at rest";
  std::printf(
      "pack of %zu clumps at rest after %.3f s: FE load %.6g N, support %.6g N, weight %.6g N\n",
      m.engine.clump_count(), m.driver->time(), load / n, reaction / n, w);
  EXPECT_NEAR(load / n, w, 0.01 * w);
  EXPECT_NEAR(reaction / n, w, 0.01 * w);
}

/// Sleeper settlement [m] at the end of each load cycle, on `floor`.
struct SleeperRun {
  std::vector<double> settlement;  // per cycle [m]
  double vibration = 0.0;          // rms sleeper velocity over the loaded cycles [m/s]
};

constexpr double kCycleFrequency = 20.0;  // [Hz]
constexpr int kCycles = 4;
constexpr double kPeakLoad = 5000.0;  // [N] (31 kPa on the 0.4 m x 0.4 m bed)

std::shared_ptr<gr::RigidWall> add_sleeper(gr::Engine& e, const Box& b) {
  double top = 0.0;
  const auto x = e.sphere_positions();
  const auto r = e.sphere_radii();
  for (std::size_t i = 0; i < x.size(); ++i) top = std::max(top, x[i].z() + r[i]);
  gr::TriangleMesh mesh;
  const double h = 0.1;
  mesh.add_box(Eigen::Vector3d(-0.49 * b.lx, -0.49 * b.ly, -0.5 * h),
               Eigen::Vector3d(0.49 * b.lx, 0.49 * b.ly, 0.5 * h));
  gr::RigidPose pose;
  pose.position = Eigen::Vector3d(0.5 * b.lx, 0.5 * b.ly, top + 0.5 * h + 1e-4);
  auto sleeper = std::make_shared<gr::RigidWall>("sleeper", mesh, 0, pose);
  const double ms = 2400.0 * 0.98 * b.lx * 0.98 * b.ly * h;
  sleeper->set_free(ms, Eigen::Vector3d::Constant(ms * 0.01), Eigen::Vector3d(0, 0, -kG));
  sleeper->set_constraints(Eigen::Vector3d(0, 0, 1), true);
  sleeper->set_load([](double t) {
    const double s = std::sin(std::numbers::pi * kCycleFrequency * std::max(0.0, t - 0.05));
    return Eigen::Vector3d(0, 0, -kPeakLoad * s * s);
  });
  e.add_boundary(sleeper);
  return sleeper;
}

/// Runs the loaded sleeper: 0.05 s of seating under its weight, then kCycles
/// haversine cycles.
/// `advance_to(t)` steps until the time is within half a step `h` of t.
template <class Advance>
SleeperRun run_sleeper(const gr::Engine& engine, gr::RigidWall& sleeper, double h,
                       Advance&& advance_to) {
  SleeperRun run;
  advance_to(0.05);
  const double z0 = sleeper.pose().position.z();
  double v2 = 0.0;
  int nv = 0;
  for (int c = 1; c <= kCycles; ++c) {
    const double t_end = 0.05 + c / kCycleFrequency;
    while (engine.time() < t_end - 0.5 * h) {
      advance_to(std::min(t_end, engine.time() + 2e-3));
      v2 += sleeper.pose().velocity.squaredNorm();
      ++nv;
    }
    run.settlement.push_back(z0 - sleeper.pose().position.z());
  }
  run.vibration = std::sqrt(v2 / nv);
  return run;
}

SleeperRun sleeper_on_plane(const Bed& bed, const Box& b, const gr::Material& floor) {
  gr::Engine e(dem_settings(0.0));
  add_materials(e, floor);
  e.add_boundary(std::make_shared<gr::PlaneWall>("floor", Eigen::Vector3d(0, 0, 0),
                                                 Eigen::Vector3d::UnitZ(), 1));
  add_side_walls(e, b);
  add_bed(e, bed);
  auto sleeper = add_sleeper(e, b);
  e.set_time_step(e.estimate_time_step());
  return run_sleeper(e, *sleeper, e.time_step(), [&](double t) {
    while (e.time() < t - 0.5 * e.time_step()) e.step(1);
  });
}

// A sleeper on a small clump bed under a few load cycles, on a very stiff FE
// block, settles like the same bed on a rigid plane (DEM only): the coupling
// adds no spurious settlement or vibration.
//
// Tolerance. The block is 1000 times stiffer than the stone: under the peak
// load (31 kPa) it compresses by 0.1 m x 31e3 Pa / 5e11 Pa ~ 6 nm, and the
// contact law on its faces is that of the plane; the two models differ by the
// FE surface's nanometre motion and by the closest-point contact geometry at
// rounding level. A granular bed under cyclic load is chaotic, so such
// differences grow into a different (equally valid) realisation of the same
// bed: the reference for "the same" is the plane run on the bed lifted by
// 1 nm, a perturbation of the size of the block's deformation. Measured
// (settlement after cycles 1-4, plane / lifted / coupled): 23.24 / 23.23 /
// 23.21, 31.94 / 31.40 / 31.61, 35.24 / 35.83 / 34.39, 36.30 / 36.08 / 36.10
// mm: the lifted bed departs by up to 0.6 mm, the coupled one by up to 0.85
// mm. Both are asserted within 2 mm per cycle (5.5 % of the 36 mm settlement;
// the former tolerance, the spread of three random beds, was 20 mm, and a
// coupling that added or lost a tenth of the settlement would fail), and the
// rms sleeper velocity over the loaded cycles (0.391 / 0.383 / 0.383 m/s)
// within 10 %.
TEST(CoupledPack, SlowSleeperOnStiffBlockSettlesLikeRigidPlane) {
  const Box box;
  gr::Material floor = stone();  // the face contact: same law on plane and FE face
  const Bed bed = settle_bed(11u, 216, box, floor);
  const SleeperRun plane = sleeper_on_plane(bed, box, floor);
  Bed lifted = bed;
  for (auto& c : lifted) c.position.z() += 1e-9;
  const SleeperRun perturbed = sleeper_on_plane(lifted, box, floor);
  // The FE block is 1000 times stiffer than the stone.
  Coupled m(bed, box, 1000.0 * kStoneE, floor);
  auto sleeper = add_sleeper(m.engine, box);
  m.start();
  const SleeperRun coupled =
      run_sleeper(m.engine, *sleeper, m.driver->fe_time_step(), [&](double t) {
        while (m.driver->time() < t - 0.5 * m.driver->fe_time_step()) m.driver->step();
      });
  // The bed really settles under the load, more in the first cycle.
  EXPECT_GT(plane.settlement.front(), 0.0);
  EXPECT_GE(plane.settlement.back(), plane.settlement.front() - 1e-5);
  for (int c = 0; c < kCycles; ++c) {
    const auto k = static_cast<std::size_t>(c);
    EXPECT_NEAR(perturbed.settlement[k], plane.settlement[k], 2e-3) << "cycle " << c + 1;
    EXPECT_NEAR(coupled.settlement[k], plane.settlement[k], 2e-3) << "cycle " << c + 1;
  }
  EXPECT_NEAR(perturbed.vibration, plane.vibration, 0.1 * plane.vibration);
  EXPECT_NEAR(coupled.vibration, plane.vibration, 0.1 * plane.vibration);
  std::printf("sleeper settlement per cycle [mm]: plane / lifted 1 nm / coupled:");
  for (int c = 0; c < kCycles; ++c) {
    const auto k = static_cast<std::size_t>(c);
    std::printf(" %.4g / %.4g / %.4g;", 1e3 * plane.settlement[k], 1e3 * perturbed.settlement[k],
                1e3 * coupled.settlement[k]);
  }
  std::printf(" rms sleeper velocity over the cycles %.4g / %.4g / %.4g m/s\n", plane.vibration,
              perturbed.vibration, coupled.vibration);
}

template <class T>
bool bit_equal(std::span<const T> a, std::span<const T> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

/// A dilute cloud of 24 stones above the block, which falls onto it.
Bed falling_cloud() {
  Bed bed;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 24; ++k) {
    BedStone c;
    c.position = Eigen::Vector3d(0.03 + 0.19 * (0.5 + 0.5 * u(rng)),
                                 0.03 + 0.19 * (0.5 + 0.5 * u(rng)), 0.03 + 0.04 * k / 3.0);
    c.orientation =
        Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized());
    bed.push_back(c);
  }
  return bed;
}

// The epoch gap filter of the FE-surface boundary skips spheres exactly: a
// coupled run (stones falling onto a moving FE block, contacts made and lost,
// several neighbour epochs and broad-phase rebuilds) gives bit-identical
// results with and without it, while the filter tests far fewer spheres.
TEST(CoupledPack, EpochGapFilterIsExact) {
  const Box box;
  const Bed bed = falling_cloud();
  gr::Material face = stone();
  face.youngs_modulus = 5e7;
  // A broad-phase margin of 2 micrometres: the block's deflection rebuilds the
  // grid (and restarts the filter's epoch list) many times.
  Coupled on(bed, box, 5e7, face, true, 2e-6), off(bed, box, 5e7, face, false, 2e-6);
  on.start();
  off.start();
  std::size_t tested_on = 0, tested_off = 0;
  std::int64_t contacts = 0;
  for (int k = 0; k < 300; ++k) {
    on.driver->step();
    off.driver->step();
    tested_on += on.iface->candidate_spheres();
    tested_off += off.iface->candidate_spheres();
    contacts += on.iface->stats().contacts;
    ASSERT_EQ(on.iface->stats().contacts, off.iface->stats().contacts) << "step " << k;
  }
  EXPECT_GT(contacts, 0);
  EXPECT_GT(on.iface->stats().rebuilds, 10);
  EXPECT_EQ(on.iface->stats().rebuilds, off.iface->stats().rebuilds);
  EXPECT_LT(tested_on, tested_off / 2);
  EXPECT_TRUE(bit_equal(on.engine.sphere_positions(), off.engine.sphere_positions()));
  EXPECT_TRUE(bit_equal(on.engine.sphere_velocities(), off.engine.sphere_velocities()));
  const Eigen::VectorXd& ua = on.block.solver->displacement();
  const Eigen::VectorXd& ub = off.block.solver->displacement();
  EXPECT_EQ(std::memcmp(ua.data(), ub.data(), sizeof(double) * ua.size()), 0);
  EXPECT_EQ(on.driver->interface_work_dem(), off.driver->interface_work_dem());
  EXPECT_TRUE(bit_equal(on.iface->handed_off_nodal_forces(), off.iface->handed_off_nodal_forces()));
  std::printf(
      "spheres tested per step: %.1f with the epoch gap filter, %.1f without; %lld grid "
      "builds\n",
      static_cast<double>(tested_on) / 300.0, static_cast<double>(tested_off) / 300.0,
      static_cast<long long>(on.iface->stats().rebuilds));
}

// A coupled run saved half-way (engine with the FE-surface boundary, FE
// solver, driver) and restored into a freshly built model continues
// bit-identically to the uninterrupted run.
TEST(CoupledRestart, ContinuationIsBitIdentical) {
  const Box box;
  Bed bed;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 24; ++k) {  // a dilute cloud that falls onto the block
    BedStone c;
    c.position = Eigen::Vector3d(0.03 + 0.19 * (0.5 + 0.5 * u(rng)),
                                 0.03 + 0.19 * (0.5 + 0.5 * u(rng)), 0.03 + 0.04 * k / 3.0);
    c.orientation =
        Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized());
    bed.push_back(c);
  }
  gr::Material face = stone();
  face.youngs_modulus = 5e7;
  auto make = [&] {
    auto m = std::make_unique<Coupled>(bed, box, 5e7, face);
    m->start();
    return m;
  };
  auto a = make();
  for (int k = 0; k < 150; ++k) a->driver->step();
  std::stringstream dem, fe, drv;
  a->engine.save(dem);
  a->block.solver->write(fe);
  a->driver->save(drv);
  for (int k = 0; k < 150; ++k) a->driver->step();

  auto b = make();
  b->engine.load(dem);
  b->block.solver->read(fe);
  b->driver->load(drv);
  for (int k = 0; k < 150; ++k) b->driver->step();

  EXPECT_GT(a->iface->stats().contacts, 0);
  EXPECT_TRUE(bit_equal(a->engine.sphere_positions(), b->engine.sphere_positions()));
  EXPECT_TRUE(bit_equal(a->engine.sphere_velocities(), b->engine.sphere_velocities()));
  const Eigen::VectorXd& ua = a->block.solver->displacement();
  const Eigen::VectorXd& ub = b->block.solver->displacement();
  EXPECT_EQ(std::memcmp(ua.data(), ub.data(), sizeof(double) * ua.size()), 0);
  EXPECT_EQ(a->driver->interface_work_dem(), b->driver->interface_work_dem());
  EXPECT_EQ(a->driver->interface_work_fe(), b->driver->interface_work_fe());
  EXPECT_EQ(a->driver->step_count(), b->driver->step_count());
  EXPECT_TRUE(bit_equal(a->iface->handed_off_nodal_forces(), b->iface->handed_off_nodal_forces()));
}

}  // namespace
