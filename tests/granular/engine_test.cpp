// Engine-level checks: save/restore equivalence, settling column (weight, energy).
#include "trackbed/granular/engine.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <random>
#include <sstream>

#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

// Asymmetric 3-sphere clump (cannot roll), mass properties of its own (principal frame).
ClumpTemplate three_sphere(double r, double density) {
  const double m = 3 * 4.0 / 3.0 * 3.141592653589793 * r * r * r * density;
  return ClumpTemplate::from_principal(
      {Eigen::Vector3d(0.8 * r, -0.3 * r, 0), Eigen::Vector3d(-0.8 * r, -0.3 * r, 0),
       Eigen::Vector3d(0, 0.6 * r, 0)},
      {r, r, 0.8 * r}, m, Eigen::Vector3d(0.9, 1.2, 1.9) * m * r * r * 0.4);
}

// A column of clumps above a floor plane with two side planes in x.
Engine make_column(int threads, int layers, std::shared_ptr<PlaneWall>* floor_out = nullptr,
                   bool side_walls = true) {
  EngineSettings s;
  s.threads = threads;
  Engine eng(s);
  Material m;
  m.restitution = 0.3;
  m.friction = 0.5;
  eng.add_material(m);
  const double r = 0.01;
  const int t = eng.add_template(three_sphere(r, m.density));
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < layers; ++k)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        ClumpInit init;
        init.position = Eigen::Vector3d(0.045 * (i - 1), 0.045 * (j - 1), 0.025 + 0.045 * k) +
                        0.003 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.orientation = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
        init.velocity = 0.1 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        eng.add_clump(t, init);
      }
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0);
  eng.add_boundary(floor);
  if (side_walls) {
    eng.add_boundary(std::make_shared<PlaneWall>("left", Eigen::Vector3d(-0.075, 0, 0),
                                                 Eigen::Vector3d::UnitX(), 0));
    TriangleMesh box;
    box.add_box(Eigen::Vector3d(0.075, -0.2, -0.1), Eigen::Vector3d(0.2, 0.2, 0.5));
    eng.add_boundary(std::make_shared<RigidWall>("right", box, 0));
  }
  if (floor_out) *floor_out = floor;
  return eng;
}

bool bit_equal(std::span<const Eigen::Vector3d> a, std::span<const Eigen::Vector3d> b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), a.size() * sizeof(Eigen::Vector3d)) == 0;
}

}  // namespace

TEST(SaveRestore, ContinuationIsBitIdentical) {
  for (int threads : {1, 2}) {
    Engine a = make_column(threads, 4);
    a.step(20000);
    std::stringstream state;
    a.save(state);
    a.step(3000);

    Engine b = make_column(threads, 4);
    b.load(state);
    EXPECT_EQ(b.step_count(), 20000);
    b.step(3000);
    EXPECT_TRUE(bit_equal(a.sphere_positions(), b.sphere_positions())) << "threads " << threads;
    EXPECT_TRUE(bit_equal(a.clump_velocities(), b.clump_velocities())) << "threads " << threads;
    EXPECT_EQ(a.time(), b.time());
    EXPECT_EQ(a.energies().dissipated, b.energies().dissipated);
    EXPECT_EQ(a.neighbor_stats().builds, b.neighbor_stats().builds);
    EXPECT_GT(a.contacts().size(), 10u);  // histories were live across the save
  }
}

// step(n) with a per-step hook (what the coupled model's sub-steps run) gives the
// numbers of n calls of step(1): the fused clump pass between steps changes
// nothing, and the hook sees each step's end time and boundary forces.
TEST(FusedSteps, StepNWithHookEqualsSingleStepsBitForBit) {
  for (const int threads : {1, 2}) {
    Engine a = make_column(threads, 4);
    Engine b = make_column(threads, 4);
    a.step(1);  // the list build and the first contacts
    b.step(1);
    double impulse_a = 0.0, impulse_b = 0.0, last_t = 0.0;
    int calls = 0;
    bool increasing = true;
    const double dt = a.time_step();
    a.step(20000, [&] {
      ++calls;
      increasing = increasing && a.time() > last_t;
      last_t = a.time();
      impulse_a += a.boundary(0).force().z() * dt;
    });
    for (int k = 0; k < 20000; ++k) {
      b.step(1);
      impulse_b += b.boundary(0).force().z() * dt;
    }
    EXPECT_EQ(calls, 20000);
    EXPECT_TRUE(increasing);
    EXPECT_EQ(last_t, b.time());
    EXPECT_EQ(impulse_a, impulse_b) << "threads " << threads;
    EXPECT_LT(impulse_a, 0.0);  // the column presses on the floor
    EXPECT_TRUE(bit_equal(a.sphere_positions(), b.sphere_positions())) << "threads " << threads;
    EXPECT_TRUE(bit_equal(a.clump_velocities(), b.clump_velocities())) << "threads " << threads;
    EXPECT_EQ(a.energies().dissipated, b.energies().dissipated);
    EXPECT_EQ(a.energies().kinetic_rotational, b.energies().kinetic_rotational);
    EXPECT_EQ(a.neighbor_stats().builds, b.neighbor_stats().builds);
  }
}

TEST(SaveRestore, LoadRejectsDifferentSetup) {
  Engine a = make_column(1, 2);
  a.step(10);
  std::stringstream state;
  a.save(state);
  Engine b = make_column(1, 3);
  EXPECT_THROW(b.load(state), std::runtime_error);
}

TEST(SettlingColumn, SlowReachesRestWithFloorCarryingTheWeight) {
  std::shared_ptr<PlaneWall> floor;
  Engine eng = make_column(2, 4, &floor, /*side_walls=*/false);
  eng.step(1);  // the clumps start apart: no elastic energy is missed at t = 0
  const Energies e0 = eng.energies();
  ASSERT_EQ(e0.elastic, 0.0);
  double mass = 0.0;
  for (std::size_t c = 0; c < eng.clump_count(); ++c)
    mass += eng.clump_state(static_cast<int>(c)).mass;
  const double weight = mass * 9.81;
  double released = 0.0, kinetic = 0.0;
  for (int k = 0; k < 100 && !(released > 0.0 && kinetic < 1e-6 * released); ++k) {
    eng.step(5000);
    const Energies e = eng.energies();
    released =
        e0.gravitational - e.gravitational + e0.kinetic_translational + e0.kinetic_rotational;
    kinetic = e.kinetic_translational + e.kinetic_rotational;
  }
  ASSERT_GT(released, 0.0);
  // At rest: kinetic energy a negligible fraction of what was released (1e-6: at 1e-5 a
  // clump may still rock enough to move the mean floor force by 0.7 %).
  EXPECT_LT(kinetic, 1e-6 * released) << "t = " << eng.time();
  // The floor carries the whole weight. At "rest" a clump may still rock slowly, so the
  // mean floor force over a short window differs from the weight by the rate of change
  // of the vertical momentum: momentum balance, floor impulse - weight T = P(T) - P(0),
  // holds exactly (velocity Verlet conserves momentum); the mean force corrected by it
  // must equal the weight to 1e-4, and the plain mean within 0.5 % (the test).
  auto momentum_z = [&] {
    double p = 0.0;
    for (std::size_t c = 0; c < eng.clump_count(); ++c) {
      const ClumpState st = eng.clump_state(static_cast<int>(c));
      p += st.mass * st.velocity.z();
    }
    return p;
  };
  const int window = 2000;
  const double p0 = momentum_z();
  double fz = 0.0;
  for (int k = 0; k < window; ++k) {
    eng.step();
    fz -= floor->force().z() / window;
  }
  const double span = window * eng.time_step();
  const double dp_rate = (momentum_z() - p0) / span;
  EXPECT_NEAR(fz - dp_rate, weight, 1e-4 * weight) << "mean floor force " << fz;
  EXPECT_NEAR(fz, weight, 0.005 * weight) << "rate of momentum change " << dp_rate;
  // Energy balance: kinetic + gravitational + elastic + dissipated is conserved.
  const double drift = eng.energies().balance() - e0.balance();
  EXPECT_LT(std::abs(drift), 0.01 * released)
      << "dissipated " << eng.energies().dissipated << " of " << released;
  EXPECT_GT(eng.coordination_number(), 2.0);
}

TEST(EngineSetup, ClearErrors) {
  Engine eng;
  EXPECT_THROW(eng.add_template(ClumpTemplate::sphere(0.01, 2000.0)),
               std::invalid_argument);  // no material
  eng.add_material(Material{});
  EXPECT_THROW(eng.add_clump(3, {}), std::invalid_argument);
  ClumpTemplate bad = ClumpTemplate::sphere(0.01, 2000.0);
  bad.principal_moments = Eigen::Vector3d(1, 1, 5);
  EXPECT_THROW(eng.add_template(bad), std::invalid_argument);
  EngineSettings s;
  s.time_step_fraction = 2.0;
  EXPECT_THROW(Engine{s}, std::invalid_argument);
}

TEST(EngineSetup, TimeStepFromEq7And8) {
  Engine eng;
  Material m;
  eng.add_material(m);
  eng.add_clump(eng.add_template(ClumpTemplate::sphere(0.0175, m.density)), {});
  eng.add_clump(eng.add_template(ClumpTemplate::sphere(0.01, m.density)), {});
  EXPECT_NEAR(eng.estimate_time_step(), 0.2 * rayleigh_time_step(m, 0.01), 1e-18);
  eng.step();
  EXPECT_DOUBLE_EQ(eng.time_step(), eng.estimate_time_step());
}

namespace {

// A dense periodic lattice of 2,744 (> 2,048: the engine runs it in parallel) slightly
// overlapping spheres under no gravity, with random velocities, so that every sphere
// has live contacts and the force pass is split into per-thread parts.
Engine make_lattice(int threads) {
  EngineSettings s;
  s.threads = threads;
  s.gravity.setZero();
  s.contact.damping = DampingModel::MassVelocity;
  const int n = 14;
  const double r = 0.01, pitch = 0.0198;
  s.periodic.periodic = {true, true, false};
  s.periodic.upper = Eigen::Vector3d(n * pitch, n * pitch, 1.0);
  Engine eng(s);
  Material m;
  m.restitution = 0.5;
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(r, m.density));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        ClumpInit init;
        init.position = Eigen::Vector3d((i + 0.5) * pitch, (j + 0.5) * pitch, 0.1 + k * pitch) +
                        1e-4 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.velocity = 0.05 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        eng.add_clump(t, init);
      }
  eng.add_boundary(std::make_shared<PlaneWall>("floor", Eigen::Vector3d(0, 0, 0.1 - pitch),
                                               Eigen::Vector3d::UnitZ(), 0));
  return eng;
}

}  // namespace

TEST(ParallelForcePass, DeterministicAndEqualToSerialUpToRounding) {
  Engine a = make_lattice(2);
  a.step(60);
  std::stringstream state;
  a.save(state);
  a.step(60);
  // Same thread count, continued from the saved state: bit-identical.
  Engine b = make_lattice(2);
  b.load(state);
  b.step(60);
  EXPECT_TRUE(bit_equal(a.sphere_positions(), b.sphere_positions()));
  EXPECT_TRUE(bit_equal(a.clump_velocities(), b.clump_velocities()));
  // One thread sums the same contact forces in another order: the trajectories agree to
  // rounding (a wrong partition, a lost or doubled spill would give O(1) differences).
  Engine c = make_lattice(1);
  c.step(120);
  ASSERT_GT(a.contacts().size(), 2 * a.sphere_count());
  double dv = 0.0, vmax = 0.0;
  for (std::size_t k = 0; k < a.clump_count(); ++k) {
    dv = std::max(dv, (a.clump_velocities()[k] - c.clump_velocities()[k]).norm());
    vmax = std::max(vmax, c.clump_velocities()[k].norm());
  }
  EXPECT_LT(dv, 1e-9 * vmax) << "max velocity " << vmax;
  EXPECT_EQ(a.contacts().size(), c.contacts().size());
}

// load() starts a fresh neighbour epoch: a static plane that kept its candidate list
// from the engine's state before load() (here: no sphere near it) must search again,
// or the loaded sphere resting on it falls through.
TEST(SaveRestore, LoadedContactsWithStaticPlanesAreFound) {
  auto make = [](double z, std::shared_ptr<PlaneWall>* floor) {
    EngineSettings s;
    s.threads = 1;
    Engine eng(s);
    Material m;
    m.restitution = 0.3;
    eng.add_material(m);
    ClumpInit init;
    init.position = Eigen::Vector3d(0, 0, z);
    eng.add_clump(eng.add_template(ClumpTemplate::sphere(0.01, m.density)), init);
    *floor =
        std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0);
    eng.add_boundary(*floor);
    return eng;
  };
  std::shared_ptr<PlaneWall> floor_a, floor_b;
  Engine resting = make(0.01, &floor_a);
  resting.step(20000);  // settles on the floor
  const double weight = resting.clump_state(0).mass * 9.81;
  ASSERT_NEAR(-floor_a->force().z(), weight, 1e-3 * weight);
  std::stringstream state;
  resting.save(state);
  Engine far = make(1.0, &floor_b);
  far.step(10);  // the plane's candidates of this epoch: none
  far.load(state);
  far.step(2000);
  EXPECT_NEAR(-floor_b->force().z(), weight, 1e-3 * weight);
  EXPECT_GT(far.clump_state(0).position.z(), 0.009);
}

// The app's DEM box_settle scenario on the engine alone: 112 soft spheres (E = 50 MPa)
// on a jittered lattice collapse into a 0.2 m x 0.2 m box with frictionless side walls,
// Cundall local damping 0.3. Regression test for a kinetic-energy burst (~5 J) reported
// near t = 2.4 s: the pack must stay at rest (no sphere spinning or flying up) and the
// floor must carry the weight.
TEST(BoxSettle, SlowPackStaysAtRestAndFloorCarriesWeight) {
  EngineSettings es;
  es.local_damping = 0.3;
  es.threads = 1;
  Engine eng(es);
  Material soft;
  soft.density = 2545;
  soft.youngs_modulus = 5e7;
  soft.poisson_ratio = 0.22;
  soft.friction = 0.5;
  soft.restitution = 0.3;
  Material wall = soft;
  wall.friction = 0.0;
  eng.add_material(soft);
  eng.add_material(wall);
  const double r = 0.02, pitch = 2 * r * 1.05, jit = 0.02 * r;
  const int tid = eng.add_template(ClumpTemplate::sphere(r, soft.density, 0));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int iz = 0; iz < 7; ++iz)
    for (int iy = 0; iy < 4; ++iy)
      for (int ix = 0; ix < 4; ++ix) {
        ClumpInit init;
        init.position =
            Eigen::Vector3d::Constant(r) + Eigen::Vector3d(ix * pitch, iy * pitch, iz * pitch);
        for (int k = 0; k < 3; ++k) init.position[k] += jit * u(rng);
        eng.add_clump(tid, init);
      }
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0);
  eng.add_boundary(floor);
  const double side = 0.2;
  eng.add_boundary(
      std::make_shared<PlaneWall>("x0", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 1));
  eng.add_boundary(
      std::make_shared<PlaneWall>("x1", Eigen::Vector3d(side, 0, 0), -Eigen::Vector3d::UnitX(), 1));
  eng.add_boundary(
      std::make_shared<PlaneWall>("y0", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), 1));
  eng.add_boundary(
      std::make_shared<PlaneWall>("y1", Eigen::Vector3d(0, side, 0), -Eigen::Vector3d::UnitY(), 1));
  const double weight = 112 * 4.0 / 3.0 * M_PI * r * r * r * soft.density * 9.81;
  const double dt = eng.time_step();
  double ke_late = 0.0, w_late = 0.0, floor_dev = 0.0;
  while (eng.time() < 3.0) {
    eng.step(static_cast<std::int64_t>(std::llround(0.01 / dt)));
    const Energies e = eng.energies();
    if (eng.time() > 2.5) {
      ke_late = std::max(ke_late, e.kinetic_translational + e.kinetic_rotational);
      for (std::size_t c = 0; c < eng.clump_count(); ++c)
        w_late = std::max(w_late, eng.clump_state(static_cast<int>(c)).angular_velocity.norm());
      floor_dev = std::max(floor_dev, std::abs(-floor->force().z() - weight));
    }
  }
  // A burst of 5 J is 1e9 times these bounds; at rest the pack holds ~1e-12 J.
  EXPECT_LT(ke_late, 1e-6) << "J, after t = 2.5 s";
  EXPECT_LT(w_late, 1e-2) << "rad/s, largest sphere spin after t = 2.5 s";
  EXPECT_LT(floor_dev, 1e-4 * weight) << "N, floor force minus weight " << weight << " N";
}

// The one-material pair loop runs the packed contact law (contact_force_plain over
// structure-of-arrays batches, its own contact-point velocity and torque algebra); a
// second, identical material sends every pair through the per-pair Eigen kernel. Both
// must give the same motion up to rounding: 216 spheres pressed into each other
// (small initial overlaps, friction, spin) on a floor, 300 steps. Without AVX2 both
// runs take the per-pair path; contact_law_test.cpp compares each path with the
// reference law of contact_model.hpp on every build.
TEST(PackedContactLaw, EqualsPerPairKernelUpToRounding) {
  auto run = [](bool two_materials) {
    EngineSettings es;
    es.threads = 1;
    es.contact.damping = DampingModel::MassVelocity;
    Engine eng(es);
    Material m;
    m.density = 2545;
    m.youngs_modulus = 5e7;
    m.poisson_ratio = 0.22;
    m.friction = 0.5;
    m.restitution = 0.5;
    eng.add_material(m);
    if (two_materials) eng.add_material(m);
    const double r = 0.01, pitch = 1.99 * r;
    const int tid = eng.add_template(ClumpTemplate::sphere(r, m.density, 0));
    const int tid2 = two_materials ? eng.add_template(ClumpTemplate::sphere(r, m.density, 1)) : tid;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int k = 0;
    for (int iz = 0; iz < 6; ++iz)
      for (int iy = 0; iy < 6; ++iy)
        for (int ix = 0; ix < 6; ++ix, ++k) {
          ClumpInit init;
          init.position = Eigen::Vector3d(ix * pitch, iy * pitch, r + iz * pitch) +
                          0.004 * r * Eigen::Vector3d(u(rng), u(rng), u(rng));
          init.velocity = 0.05 * Eigen::Vector3d(u(rng), u(rng), u(rng));
          init.angular_velocity = 5.0 * Eigen::Vector3d(u(rng), u(rng), u(rng));
          eng.add_clump(k % 2 ? tid2 : tid, init);
        }
    eng.add_boundary(
        std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
    eng.step(300);
    std::vector<double> state;
    for (std::size_t c = 0; c < eng.clump_count(); ++c) {
      const ClumpState s = eng.clump_state(static_cast<int>(c));
      for (int a = 0; a < 3; ++a) {
        state.push_back(s.velocity[a]);
        state.push_back(s.angular_velocity[a] * r);
      }
    }
    return std::make_pair(state, eng.contacts().size());
  };
  const auto [packed, n_packed] = run(false);
  const auto [scalar, n_scalar] = run(true);
  ASSERT_EQ(packed.size(), scalar.size());
  EXPECT_EQ(n_packed, n_scalar);
  EXPECT_GT(n_packed, 100u);  // still in contact at the end (125 measured)
  double vmax = 0.0, dmax = 0.0;
  for (std::size_t k = 0; k < packed.size(); ++k) {
    vmax = std::max(vmax, std::abs(packed[k]));
    dmax = std::max(dmax, std::abs(packed[k] - scalar[k]));
  }
  EXPECT_GT(vmax, 1e-3);  // the pack really moves
  // Measured 1.0e-14 of 0.19 m/s.
  EXPECT_LT(dmax, 1e-9 * vmax) << "largest velocity difference, m/s (largest " << vmax << ")";
}

namespace {

// The Hertz overlap of a sphere of radius r [m] and mass m [kg] resting on a
// plane of its own material under gravity g [m/s^2]: m g = 4/3 E* sqrt(r) d^1.5,
// E* = E / (2 (1 - v^2)) (material.hpp, eq. (23)).
double resting_overlap(const Material& mat, double r, double m, double g) {
  const double e_star = mat.youngs_modulus / (2.0 * (1.0 - mat.poisson_ratio * mat.poisson_ratio));
  return std::pow(m * g / (4.0 / 3.0 * e_star * std::sqrt(r)), 2.0 / 3.0);
}

}  // namespace

// replace_material changes the contact law from the next step: a sphere
// resting on a plane of its material sinks to the Hertz overlap of the new
// modulus (10x stiffer: 10^(-2/3) of the old overlap), which a stale pair
// table (the old overlap, 4.6x too deep) cannot meet.
TEST(EngineSetup, ReplaceMaterialStiffensTheRestingOverlap) {
  EngineSettings s;
  s.local_damping = 0.5;
  Engine eng(s);
  Material mat;
  mat.youngs_modulus = 5e7;
  eng.add_material(mat);
  const double r = 0.01;
  const auto sphere = ClumpTemplate::sphere(r, mat.density);
  ClumpInit init;
  init.position = Eigen::Vector3d(0, 0, r);
  eng.add_clump(eng.add_template(sphere), init);
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  auto settle_overlap = [&] {
    eng.set_time_step(eng.estimate_time_step());
    eng.step(std::llround(0.05 / eng.time_step()));
    return r - eng.clump_positions()[0].z();
  };
  const double soft = settle_overlap();
  EXPECT_NEAR(soft, resting_overlap(mat, r, sphere.mass, 9.81), 1e-6 * soft);
  Material stiff = mat;
  stiff.youngs_modulus = 5e8;
  eng.replace_material(0, stiff);
  const double hard = settle_overlap();
  EXPECT_NEAR(hard, resting_overlap(stiff, r, sphere.mass, 9.81), 1e-6 * hard);
  EXPECT_NEAR(hard / soft, std::pow(10.0, -2.0 / 3.0), 1e-5);
  EXPECT_DOUBLE_EQ(eng.material(0).youngs_modulus, 5e8);

  Material heavier = stiff;
  heavier.density *= 2.0;
  EXPECT_THROW(eng.replace_material(0, heavier), std::invalid_argument);  // masses are fixed
  EXPECT_THROW(eng.replace_material(0, Material::rigid(0.5, 0.5)), std::invalid_argument);
  EXPECT_THROW(eng.replace_material(1, stiff), std::invalid_argument);  // no material 1
}
