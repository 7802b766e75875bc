// The coupling with the real engines: granular::Engine on one side,
// continuum::Newmark on a hex20 block on the other (issue 6 tests).
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <numbers>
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
          double rayleigh_mass) {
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
TEST(CoupledEngines, SphereRestingOnElasticBlockReactionEqualsWeight) {
  const double w = kMass * kG;
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(0.09375, 0.09375), Eigen::Vector2d(0.125, 0.125),
        Eigen::Vector2d(0.125, 0.09375), Eigen::Vector2d(0.1107, 0.1419)}) {
    FeBlock block({0.25, 0.25, 0.1}, 4, 4, 2, 5e7, 0.3, 2000.0, 300.0);
    Dem dem(5e7, 0.3, 0.3, true, true);
    cp::FeSurfaceBoundaryOptions bo;
    bo.material = dem.face_material;
    auto iface = std::make_shared<cp::FeSurfaceBoundary>(*block.surface, bo);
    dem.engine->add_boundary(iface);
    dem.engine->add_clump(0, {.position = Eigen::Vector3d(p.x(), p.y(), kR)});
    cp::GranularSubdomain dem_side(*dem.engine);
    cp::NewmarkSubdomain fe_side(*block.solver);
    cp::SubcyclingDriver driver(dem_side, fe_side, *iface,
                                fixed_ratio(40, dem.engine->estimate_time_step()));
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
    const auto& last = driver.history().back();
    EXPECT_NEAR(last.applied.force.z(), -w, 1e-3 * w) << p.transpose();
    EXPECT_NEAR(sum / count, w, 1e-3 * w) << p.transpose();
    // The sphere stayed where it was put (no spurious sliding on the face).
    const Eigen::Vector3d x = dem.engine->clump_state(0).position;
    EXPECT_NEAR((x.head<2>() - p).norm(), 0.0, 1e-5) << p.transpose();
  }
}

struct Impact {
  double peak_force = 0.0;        // largest |F_z| on the boundary [N]
  double contact_duration = 0.0;  // time with a non-zero boundary force [s]
  double max_energy_error = 0.0;  // max |E - E0| / E_kin0 over the run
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
// plane of the block's material when `rigid`), sampled every DEM step.
Impact drop(double e_block, int substeps, double dt, double duration, bool rigid) {
  FeBlock block({0.25, 0.25, 0.1}, 2, 2, 1, e_block, 0.3, 2000.0, 0.0);
  Dem dem(e_block, 0.3, 1.0, false, false);
  std::shared_ptr<cp::FeSurfaceBoundary> iface;
  if (rigid) {
    dem.engine->add_boundary(std::make_shared<gr::PlaneWall>(
        "plane", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), dem.face_material));
  } else {
    cp::FeSurfaceBoundaryOptions bo;
    bo.material = dem.face_material;
    iface = std::make_shared<cp::FeSurfaceBoundary>(*block.surface, bo);
    dem.engine->add_boundary(iface);
  }
  const double v0 = 0.5;
  dem.engine->add_clump(0, {.position = Eigen::Vector3d(0.1107, 0.0919, kR + 1e-7),
                            .velocity = Eigen::Vector3d(0.0, 0.0, -v0)});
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
    r.max_energy_error = std::max(r.max_energy_error, std::abs(energy() - e0) / ek0);
  });
  e0 = energy();
  if (rigid) {
    while (dem_side.time() < duration) dem_side.advance(dt);
  } else {
    cp::SubcyclingDriver driver(dem_side, fe_side, *iface, fixed_ratio(substeps, dt));
    driver.run_until(duration);
  }
  return r;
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
  EXPECT_GT(k400.max_energy_error, k40.max_energy_error);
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
