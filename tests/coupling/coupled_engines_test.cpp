// The coupling with the real engines: granular::Engine on one side,
// continuum::Newmark on a hex20 block on the other (issue 6 tests).
#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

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

constexpr double kR = 0.0175;    // ballast sphere radius [m] (DESIGN.md §3.1)
constexpr double kRho = 2545.0;  // ballast density [kg/m^3]
const double kMass = 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * kRho;
constexpr double kG = 9.81;

/// A linear elastic hex20 block, bottom fixed, its top face set "z_max" coupled.
struct FeBlock {
  std::unique_ptr<cn::Model> model;
  std::unique_ptr<cn::Newmark> solver;
  std::unique_ptr<cn::FaceSetSurface> surface;
  std::vector<std::int32_t> bottom;

  FeBlock(const Eigen::Vector3d& lengths, int nx, int ny, int nz, double e, double nu, double rho,
          double rayleigh_mass, bool held_load = false) {
    cn::BoxMeshSpec spec;
    spec.lengths = lengths;
    spec.nx = nx;
    spec.ny = ny;
    spec.nz = nz;
    spec.origin = Eigen::Vector3d(0.0, 0.0, -lengths.z());  // top at z = 0
    cn::Mesh mesh = cn::make_box_mesh(spec);
    bottom = mesh.node_sets.at("z_min");
    model = std::make_unique<cn::Model>(std::move(mesh),
                                        std::vector<cn::Region>{{cn::LinearElastic{e, nu}, rho}});
    model->fix_node_set("z_min", {true, true, true});
    cn::DynamicOptions opt;
    opt.damping.mass = rayleigh_mass;
    if (held_load) opt.extra_force_sampling = cn::ExtraForceSampling::HeldConstant;
    solver = std::make_unique<cn::Newmark>(*model, opt);
    solver->initialize(0.0);
    surface = std::make_unique<cn::FaceSetSurface>(*solver, "z_max");
  }

  /// Vertical support reaction at the fixed bottom [N]: sum of (K_0 u)_z there
  /// (linear model; the static part, free of the inertia terms).
  double support_reaction_z() const {
    const Eigen::VectorXd f = model->elastic_stiffness() * solver->displacement();
    double r = 0.0;
    for (const auto n : bottom) r += f[3 * n + 2];
    return r;
  }
};

struct Dem {
  std::unique_ptr<gr::Engine> engine;
  int sphere_material = 0, face_material = 1;
  Dem(double e_face, double nu_face, double restitution, bool damping, bool friction) {
    gr::EngineSettings s;
    s.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
    s.contact.damping = damping ? gr::DampingModel::Viscoelastic : gr::DampingModel::None;
    s.contact.tangential =
        friction ? gr::TangentialModel::CoulombHistory : gr::TangentialModel::None;
    s.threads = 1;
    engine = std::make_unique<gr::Engine>(s);
    gr::Material ballast;  // DESIGN.md §6: E = 5e9 Pa, v = 0.22
    ballast.density = kRho;
    ballast.restitution = restitution;
    gr::Material face = ballast;
    face.youngs_modulus = e_face;
    face.poisson_ratio = nu_face;
    sphere_material = engine->add_material(ballast);
    face_material = engine->add_material(face);
    engine->add_template(gr::ClumpTemplate::sphere(kR, kRho, sphere_material));
  }
};

// A sphere at rest on an elastic block: the support reaction of the block
// equals the sphere's weight within 0.1%, wherever it sits relative to the
// face nodes (face centre, corner node, mid-side node, arbitrary point).
void expect_resting_reaction_equals_weight(const Eigen::Vector2d& p, cp::FaceMotion motion,
                                           int substeps) {
  const double w = kMass * kG;
  FeBlock block({0.25, 0.25, 0.1}, 4, 4, 2, 5e7, 0.3, 2000.0, 300.0);
  Dem dem(5e7, 0.3, 0.3, true, true);
  cp::FeSurfaceBoundaryOptions bo;
  bo.material = dem.face_material;
  bo.motion = motion;
  auto iface = std::make_shared<cp::FeSurfaceBoundary>(*block.surface, bo);
  dem.engine->add_boundary(iface);
  dem.engine->add_clump(0, {.position = Eigen::Vector3d(p.x(), p.y(), kR)});
  cp::GranularSubdomain dem_side(*dem.engine);
  cp::NewmarkSubdomain fe_side(*block.solver);
  cp::SubcyclingOptions so = fixed_ratio(substeps, dem.engine->estimate_time_step());
  so.contact = cp::stiffest_interface_contact(*dem.engine, *iface);
  cp::SubcyclingDriver driver(dem_side, fe_side, *iface, so);
  driver.run_until(0.15);
  // At rest the sphere's load is steady, but the block keeps ringing in its
  // high modes (Newmark's average-acceleration rule does not damp them and
  // mass-proportional damping barely does): the support reaction is read as
  // its mean over the next 20 ms.
  double sum = 0.0;
  int count = 0;
  const double t_end = driver.time() + 0.02;
  while (driver.time() < t_end) {
    driver.step();
    sum += block.support_reaction_z();
    ++count;
  }
  const auto& last = driver.last_step();
  EXPECT_NEAR(last.applied.force.z(), -w, 1e-3 * w) << p.transpose();
  EXPECT_NEAR(sum / count, w, 1e-3 * w) << p.transpose();
  // The sphere stayed where it was put (no spurious sliding on the face).
  const Eigen::Vector3d x = dem.engine->clump_state(0).position;
  EXPECT_NEAR((x.head<2>() - p).norm(), 0.0, 1e-5) << p.transpose();
}

TEST(CoupledEngines, SphereRestingOnElasticBlockReactionEqualsWeight) {
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(0.09375, 0.09375), Eigen::Vector2d(0.125, 0.125),
        Eigen::Vector2d(0.125, 0.09375), Eigen::Vector2d(0.1107, 0.1419)}) {
    expect_resting_reaction_equals_weight(p, cp::FaceMotion::Held, 40);
  }
}

// Extrapolated faces at their automatic K (7 here) carry a sphere resting on
// a corner node, where the undamped high modes ring (at K = 40 they do not:
// like Predicted, the extrapolation then feeds the ringing and the sphere is
// thrown off), and inside a face.
TEST(CoupledEngines, SphereRestingOnExtrapolatedFacesAtTheirLimit) {
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(0.125, 0.125), Eigen::Vector2d(0.1107, 0.1419)}) {
    expect_resting_reaction_equals_weight(p, cp::FaceMotion::Extrapolated, 0);
  }
}

struct Impact {
  double peak_force = 0.0;        // largest |F_z| on the boundary [N]
  double contact_duration = 0.0;  // time with a non-zero boundary force [s]
  double max_energy_error = 0.0;  // max |E - E0| / E_kin0 over the run
  double rebound = 0.0;           // sphere's vertical velocity at the end / impact speed
  int substeps = 0;               // K the driver ran with
  cp::SubstepLimit limit;         // what the driver's substep_limit() gave
  cp::InterfaceContact contact;   // stiffest_interface_contact() of the model
};

/// How a drop is coupled.
struct DropSetup {
  int substeps = 40;  ///< K; 0: from the contact time (SubcyclingOptions' default)
  double dt = 0.0;    ///< DEM step [s]; 0: the engine's default (0.2 of the Rayleigh step)
  cp::FaceMotion motion = cp::FaceMotion::Held;
  /// FeLoadSampling::HeldConstant with continuum ExtraForceSampling::HeldConstant
  /// (the app's coupling); false: Trapezoidal with EndOfStep.
  bool held_load = false;
  bool pass_contact = true;  ///< give the driver the stiffest contact
  bool log = true;           ///< SubcyclingOptions::log (false: a decomposed model's other ranks)
  Eigen::Vector2d at = Eigen::Vector2d(0.1107, 0.0919);  ///< impact point on the face [m]
};

/// The DEM side with an observer called after every DEM step.
class ObservedDem final : public cp::TimeSteppingSubdomain {
 public:
  ObservedDem(cp::TimeSteppingSubdomain& inner, std::function<void()> observe)
      : inner_(inner), observe_(std::move(observe)) {}
  [[nodiscard]] std::string name() const override { return inner_.name(); }
  [[nodiscard]] double time() const override { return inner_.time(); }
  void advance(double dt) override {
    inner_.advance(dt);
    observe_();
  }
  [[nodiscard]] double mechanical_energy() const override { return inner_.mechanical_energy(); }

 private:
  cp::TimeSteppingSubdomain& inner_;
  std::function<void()> observe_;
};

// Undamped, frictionless drop at 0.5 m/s onto the block (or onto a rigid
// plane of the block's material when `rigid`): force and contact sampled every
// DEM step, the energy every DEM step on the plane and every coupled step on
// the block.
Impact drop(double e_block, const DropSetup& setup, double duration, bool rigid) {
  FeBlock block({0.25, 0.25, 0.1}, 2, 2, 1, e_block, 0.3, 2000.0, 0.0, setup.held_load);
  Dem dem(e_block, 0.3, 1.0, false, false);
  std::shared_ptr<cp::FeSurfaceBoundary> iface;
  if (rigid) {
    dem.engine->add_boundary(std::make_shared<gr::PlaneWall>(
        "plane", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), dem.face_material));
  } else {
    cp::FeSurfaceBoundaryOptions bo;
    bo.material = dem.face_material;
    bo.motion = setup.motion;
    bo.fe_load =
        setup.held_load ? cp::FeLoadSampling::HeldConstant : cp::FeLoadSampling::Trapezoidal;
    iface = std::make_shared<cp::FeSurfaceBoundary>(*block.surface, bo);
    dem.engine->add_boundary(iface);
  }
  const double v0 = 0.5;
  dem.engine->add_clump(0, {.position = Eigen::Vector3d(setup.at.x(), setup.at.y(), kR + 1e-7),
                            .velocity = Eigen::Vector3d(0.0, 0.0, -v0)});
  const double dt = setup.dt > 0.0 ? setup.dt : dem.engine->estimate_time_step();
  dem.engine->set_time_step(dt);
  cp::GranularSubdomain granular(*dem.engine);
  cp::NewmarkSubdomain fe_side(*block.solver);
  const double ek0 = 0.5 * kMass * v0 * v0;
  Impact r;
  double e0 = 0.0;
  auto energy = [&] {
    return granular.mechanical_energy() + (rigid ? 0.0 : fe_side.mechanical_energy());
  };
  ObservedDem dem_side(granular, [&] {
    const double f = std::abs(dem.engine->boundary(0).force().z());
    r.peak_force = std::max(r.peak_force, f);
    if (f > 0.0) r.contact_duration += dt;
    if (rigid) r.max_energy_error = std::max(r.max_energy_error, std::abs(energy() - e0) / ek0);
  });
  e0 = energy();
  if (rigid) {
    while (dem_side.time() < duration) dem_side.advance(dt);
  } else {
    cp::SubcyclingOptions so = fixed_ratio(setup.substeps, dt);
    r.contact = cp::stiffest_interface_contact(*dem.engine, *iface, v0);
    if (setup.pass_contact) so.contact = r.contact;
    so.log = setup.log;
    cp::SubcyclingDriver driver(dem_side, fe_side, *iface, so);
    r.substeps = driver.options().substeps;
    r.limit = driver.substep_limit();
    // The coupled energy is sampled where both sides are at the same time,
    // after each coupled step (within the DEM window the FE is a step behind).
    const double h = driver.fe_time_step();
    while (driver.time() + 0.5 * h <= duration) {
      driver.step();
      r.max_energy_error = std::max(r.max_energy_error, std::abs(energy() - e0) / ek0);
    }
    r.rebound = dem.engine->clump_state(0).velocity.z() / v0;
  }
  return r;
}

Impact drop(double e_block, int substeps, double dt, double duration, bool rigid) {
  return drop(e_block, DropSetup{.substeps = substeps, .dt = dt}, duration, rigid);
}

/// Hertz contact duration of a sphere on a rigid plane, 3.2145 (m / Kn)^(2/5) v^(-1/5).
double hertz_duration(double e_face, double nu_face, double v) {
  const double es = 1.0 / ((1.0 - 0.22 * 0.22) / 5e9 + (1.0 - nu_face * nu_face) / e_face);
  const double kn = 4.0 / 3.0 * es * std::sqrt(kR);
  return 3.2145 * std::pow(kMass / kn, 0.4) * std::pow(v, -0.2);
}

// Energy (kinetic, gravitational and contact elastic of the DEM; kinetic and
// strain energy of the FE) is conserved through an undamped impact within 2%
// for K = 1 and K = 40 when the FE step is short against the contact; the
// error grows when it is not.
TEST(CoupledEngines, DroppedSphereConservesEnergyForK1AndK40) {
  const double tc = hertz_duration(5e7, 0.3, 0.5);
  const double dt = tc / 2000.0;
  const Impact k1 = drop(5e7, 1, dt, 2.5 * tc, false);
  const Impact k40 = drop(5e7, 40, dt, 2.5 * tc, false);
  const Impact k400 = drop(5e7, 400, dt, 2.5 * tc, false);
  std::printf(
      "coupled impact: t_c = %.3e s; energy error K=1 %.2e, K=40 %.2e, K=400 %.2e "
      "(dt_FE/t_c = 0.2); peak force %.1f N\n",
      tc, k1.max_energy_error, k40.max_energy_error, k400.max_energy_error, k40.peak_force);
  EXPECT_GT(k1.peak_force, 10.0);
  EXPECT_LT(k1.max_energy_error, 0.02);
  EXPECT_LT(k40.max_energy_error, 0.02);
  // K = 400 (dt_FE = t_c / 5) is beyond what the 2 % tolerance allows here
  // (substep_limit: K <= 40): it errs by 2.3 % (measured), asserted above 1 %
  // and below the first-order error model's bound c1 K dt / t_c = 0.2
  // (substep_limit.hpp).
  EXPECT_GT(k400.max_energy_error, 0.01);
  EXPECT_LT(k400.max_energy_error,
            cp::predicted_impact_energy_error(tc, dt, 400, cp::FaceMotion::Held));
  EXPECT_GT(k400.max_energy_error, 2.0 * k40.max_energy_error);
  EXPECT_EQ(k40.limit.max_substeps, 40);  // 0.02 / (c1 dt / t_c) = 40
}

// The library's contact duration is Hertz's, that of the DEM-only impact on a
// rigid plane of the block's material (within 1 %: the DEM step t_c / 400
// resolves it to 0.25 %, the force is sampled per step), and
// stiffest_interface_contact reads the model's sphere and face.
TEST(CoupledEngines, HertzContactDurationIsTheDemImpacts) {
  const double tc = hertz_duration(5e7, 0.3, 0.5);
  const Impact plane = drop(5e7, 1, tc / 400.0, 2.0 * tc, true);
  const Impact block = drop(5e7, DropSetup{.substeps = 1, .dt = tc / 400.0}, 0.0, false);
  EXPECT_DOUBLE_EQ(block.contact.sphere_radius, kR);
  EXPECT_NEAR(block.contact.sphere_mass, kMass, 1e-12 * kMass);
  EXPECT_DOUBLE_EQ(block.contact.sphere_youngs_modulus, 5e9);
  EXPECT_DOUBLE_EQ(block.contact.face_youngs_modulus, 5e7);
  EXPECT_DOUBLE_EQ(block.contact.face_poisson_ratio, 0.3);
  const double t_lib = cp::hertz_contact_duration(block.contact);
  EXPECT_NEAR(t_lib, plane.contact_duration, 0.01 * plane.contact_duration);
  EXPECT_NEAR(t_lib, block.limit.contact_duration, 1e-12 * t_lib);
}

// The drop at the options users get: the engine's default DEM step (0.2 of
// the Rayleigh step: t_c = 141 DEM steps on this block), K chosen from the
// contact time (SubcyclingOptions' default), held faces with the held-constant
// FE load on both sides (the app's coupling), inside a face and on the centre
// node (the lightest FE response of this block). The impact keeps its energy
// within the 2 % the automatic K (2) is chosen for, and within the error
// model's prediction for that K (substep_limit.hpp: held faces are first
// order, err <= c1 K dt / t_c, c1 = 1 from the worst case, a stone on a corner
// node of a finer block; here c1 is 0.25 inside the face, 0.5 on the node).
// Measured: 0.32 % inside the face, 0.73 % on the node. The library's former
// default, K = 40, errs by 4.4 % and 10.6 % (and up to 25 % on the nodes of a
// finer block): asserted above 2 % and within the model's 0.28. The rebound
// against the converged one (K = 1, dt = t_c / 2000; the block keeps some
// 18 % of the energy as vibration): within 1 % at the automatic K (measured
// 0.2 % and 0.3 % low), while K = 40 is 1.9 % and 6.9 % low.
TEST(CoupledEngines, DroppedSphereKeepsEnergyAtDefaultOptions) {
  const double tc = hertz_duration(5e7, 0.3, 0.5);
  for (const Eigen::Vector2d& at :
       {Eigen::Vector2d(0.1107, 0.0919), Eigen::Vector2d(0.125, 0.125)}) {
    DropSetup app{.substeps = 0, .dt = 0.0, .motion = cp::FaceMotion::Held, .held_load = true};
    app.at = at;
    const Impact automatic = drop(5e7, app, 3.0 * tc, false);
    const double dt = tc / automatic.limit.steps_per_contact;
    EXPECT_GT(automatic.peak_force, 10.0);  // it did hit
    EXPECT_EQ(automatic.substeps, 2);
    EXPECT_EQ(automatic.substeps, automatic.limit.max_substeps);
    EXPECT_TRUE(automatic.limit.resolved);
    EXPECT_LT(automatic.max_energy_error, 0.02) << at.transpose();
    EXPECT_LE(automatic.max_energy_error, automatic.limit.energy_error) << at.transpose();
    app.substeps = 40;
    const Impact k40 = drop(5e7, app, 3.0 * tc, false);
    const double bound40 = cp::predicted_impact_energy_error(tc, dt, 40, cp::FaceMotion::Held);
    EXPECT_GT(k40.max_energy_error, 0.02) << at.transpose();
    EXPECT_LT(k40.max_energy_error, bound40) << at.transpose();
    DropSetup fine{.substeps = 1, .dt = tc / 2000.0, .held_load = true};
    fine.at = at;
    const Impact converged = drop(5e7, fine, 3.0 * tc, false);
    EXPECT_NEAR(automatic.rebound, converged.rebound, 0.01 * converged.rebound) << at.transpose();
    // Extrapolated faces are second order: the automatic K is larger (7) and
    // the impact keeps 2 % as well (measured 0.44 % and 0.79 %).
    DropSetup ex = app;
    ex.substeps = 0;
    ex.motion = cp::FaceMotion::Extrapolated;
    const Impact extrapolated = drop(5e7, ex, 3.0 * tc, false);
    EXPECT_GT(extrapolated.substeps, automatic.substeps);
    EXPECT_LT(extrapolated.max_energy_error, 0.02) << at.transpose();
    EXPECT_LE(extrapolated.max_energy_error, extrapolated.limit.energy_error) << at.transpose();
    std::printf(
        "default options, impact at (%.4f, %.4f): t_c = %.4e s = %.1f DEM steps; held faces: "
        "automatic K = %d energy error %.4f (model %.4f) rebound %.4f, K = 40 %.4f (model "
        "%.3f) rebound %.4f, converged rebound %.4f; extrapolated faces: K = %d energy error "
        "%.4f\n",
        at.x(), at.y(), automatic.limit.contact_duration, automatic.limit.steps_per_contact,
        automatic.substeps, automatic.max_energy_error, automatic.limit.energy_error,
        automatic.rebound, k40.max_energy_error, bound40, k40.rebound, converged.rebound,
        extrapolated.substeps, extrapolated.max_energy_error);
  }
}

// Automatic K needs the contact; a K beyond the limit is warned about once.
TEST(CoupledEngines, SubstepsBeyondTheContactLimitWarn) {
  const double tc = hertz_duration(5e7, 0.3, 0.5);
  EXPECT_THROW(drop(5e7, DropSetup{.substeps = 0, .pass_contact = false}, tc, false),
               std::invalid_argument);
  auto sink = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(16);
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  auto warnings = [&] {
    int n = 0;
    for (const auto& line : sink->last_formatted()) {
      if (line.find("cannot resolve the interface contacts") != std::string::npos) ++n;
    }
    return n;
  };
  drop(5e7, DropSetup{.substeps = 2}, 0.0, false);  // within the limit at the default step
  const int quiet = warnings();
  drop(5e7, DropSetup{.substeps = 40}, 0.0, false);
  const int loud = warnings();
  drop(5e7, DropSetup{.substeps = 40, .pass_contact = false}, 0.0, false);  // nothing to check
  const int unknown = warnings();
  drop(5e7, DropSetup{.substeps = 40, .log = false}, 0.0, false);  // told not to log
  const int silent = warnings();
  spdlog::set_default_logger(previous);
  EXPECT_EQ(quiet, 0);
  EXPECT_EQ(loud, 1);
  EXPECT_EQ(unknown, 1);
  EXPECT_EQ(silent, 1);
}

// On a block 1000 times stiffer than the sphere the impact is that on a rigid
// plane of the same material: peak force and contact duration within 1%.
TEST(CoupledEngines, StiffBlockActsLikeRigidPlane) {
  const double e_block = 1000.0 * 5e9;
  const double tc = hertz_duration(e_block, 0.3, 0.5);
  const double dt = tc / 400.0;
  const Impact plane = drop(e_block, 40, dt, 2.0 * tc, true);
  const Impact block = drop(e_block, 40, dt, 2.0 * tc, false);
  std::printf("stiff block vs plane: peak %.2f vs %.2f N, duration %.4e vs %.4e s (Hertz %.4e)\n",
              block.peak_force, plane.peak_force, block.contact_duration, plane.contact_duration,
              tc);
  EXPECT_NEAR(plane.contact_duration, tc, 0.01 * tc);  // the DEM-only reference is Hertz's
  EXPECT_NEAR(block.peak_force, plane.peak_force, 0.01 * plane.peak_force);
  EXPECT_NEAR(block.contact_duration, plane.contact_duration, 0.01 * plane.contact_duration);
}

}  // namespace
