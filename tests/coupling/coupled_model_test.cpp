// The coupled model (coupling/coupled_model.hpp): its derived choices, its
// steps against the same model assembled by hand, its observer, its state.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "trackbed/continuum/face_set_surface.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/coupling/coupled_model.hpp"
#include "trackbed/coupling/subdomains.hpp"
#include "trackbed/coupling/substep_limit.hpp"
#include "trackbed/granular/engine.hpp"

namespace {

namespace cn = trackbed::continuum;
namespace gr = trackbed::granular;
namespace cp = trackbed::coupling;

constexpr double kR = 0.0175;  // sphere radius [m]
constexpr double kG = 9.81;    // [m/s^2]
constexpr double kE = 5e7;     // block E [Pa]
constexpr double kNu = 0.3;    // block nu [-]

/// A hex20 block 0.25 x 0.25 x 0.1 m, top at z = 0, bottom fixed; with
/// `two_blocks` the elements of x > 0.125 m are a second, stiffer block.
struct Block {
  std::unique_ptr<cn::Model> model;
  std::unique_ptr<cn::Newmark> solver;
  explicit Block(cn::ExtraForceSampling sampling, bool two_blocks = false) {
    cn::BoxMeshSpec spec;
    spec.lengths = Eigen::Vector3d(0.25, 0.25, 0.1);
    spec.nx = spec.ny = 2;
    spec.nz = 1;
    spec.origin = Eigen::Vector3d(0.0, 0.0, -0.1);
    cn::Mesh mesh = cn::make_box_mesh(spec);
    std::vector<cn::Region> regions{{cn::LinearElastic{kE, kNu}, 2000.0}};
    if (two_blocks) {
      mesh.block_names = {"soft", "stiff"};
      for (std::size_t e = 0; e < mesh.elements.size(); ++e)
        mesh.element_block[e] =
            mesh.nodes[static_cast<std::size_t>(mesh.elements[e][0])].x() > 0.1 ? 1 : 0;
      regions.push_back({cn::LinearElastic{2 * kE, 0.25}, 2000.0});
    }
    model = std::make_unique<cn::Model>(std::move(mesh), regions);
    model->fix_node_set("z_min", {true, true, true});
    cn::DynamicOptions opt;
    opt.damping.mass = 300.0;
    opt.extra_force_sampling = sampling;
    solver = std::make_unique<cn::Newmark>(*model, opt);
    solver->initialize(0.0);
  }
};

/// An engine with one stone material and three spheres dropped onto the block.
std::unique_ptr<gr::Engine> stones() {
  gr::EngineSettings s;
  s.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  s.threads = 1;
  auto e = std::make_unique<gr::Engine>(s);
  e->add_material(gr::Material{});
  e->add_template(gr::ClumpTemplate::sphere(kR, 2545.0, 0));
  for (int k = 0; k < 3; ++k)
    e->add_clump(0, {.position = Eigen::Vector3d(0.05 + 0.07 * k, 0.11, kR + 0.002 * k)});
  return e;
}

TEST(CoupledModel, DerivesSamplingMaterialTimesAndRatio) {
  for (const auto sampling :
       {cn::ExtraForceSampling::EndOfStep, cn::ExtraForceSampling::HeldConstant}) {
    Block block(sampling);
    auto engine = stones();
    cp::CoupledModelOptions o;
    o.surface_contact.friction = 0.3;
    cp::CoupledModel m(*engine, *block.solver, "z_max", o);
    EXPECT_EQ(m.load_sampling(), sampling == cn::ExtraForceSampling::HeldConstant
                                     ? cp::FeLoadSampling::HeldConstant
                                     : cp::FeLoadSampling::Trapezoidal);
    // The FE's E and nu, exactly, in a material added to the engine; the rest
    // from surface_contact.
    ASSERT_EQ(m.surface_material(), 1);
    EXPECT_EQ(engine->material(1).youngs_modulus, kE);
    EXPECT_EQ(engine->material(1).poisson_ratio, kNu);
    EXPECT_EQ(engine->material(1).friction, 0.3);
    EXPECT_EQ(m.interface().material(), 1);
    EXPECT_EQ(m.interface_index(), 0);
    EXPECT_EQ(m.step_count(), 0);
    m.start();
    // K: substep_limit's for the stiffest contact at the engine's step.
    const cp::SubstepLimit lim =
        cp::substep_limit(cp::stiffest_interface_contact(*engine, m.interface()),
                          engine->time_step(), m.interface().motion(), 0.02);
    EXPECT_EQ(m.driver().options().substeps, lim.max_substeps);
    EXPECT_GE(lim.max_substeps, 1);
    EXPECT_EQ(m.fe_time_step(), lim.max_substeps * engine->time_step());
  }
}

// The same model assembled by hand (FaceSetSurface, FeSurfaceBoundary with the
// matching sampling and material, the library's adapters, SubcyclingDriver)
// steps bit for bit as the CoupledModel, and the saved states are the same bytes.
TEST(CoupledModel, StepsAsTheHandAssembledDriver) {
  Block ref_block(cn::ExtraForceSampling::HeldConstant),
      block(cn::ExtraForceSampling::HeldConstant);
  auto ref_engine = stones(), engine = stones();
  const int face =
      ref_engine->add_material(gr::Material{.youngs_modulus = kE, .poisson_ratio = kNu});
  cn::FaceSetSurface surface(*ref_block.solver, "z_max");
  cp::FeSurfaceBoundaryOptions bo;
  bo.material = face;
  bo.fe_load = cp::FeLoadSampling::HeldConstant;
  auto iface = std::make_shared<cp::FeSurfaceBoundary>(surface, bo);
  ref_engine->add_boundary(iface);
  cp::GranularSubdomain dem_side(*ref_engine);
  cp::NewmarkSubdomain fe_side(*ref_block.solver);
  cp::SubcyclingOptions so;
  so.substeps = 7;
  so.dem_time_step = ref_engine->time_step();
  cp::SubcyclingDriver driver(dem_side, fe_side, *iface, so);

  cp::CoupledModelOptions o;
  o.substeps = 7;
  cp::CoupledModel m(*engine, *block.solver, "z_max", o);
  for (int k = 0; k < 60; ++k) {
    const auto& a = driver.step();
    const auto& b = m.step();
    ASSERT_EQ(a.time, b.time);
    ASSERT_EQ(a.applied.force, b.applied.force) << "step " << k;
    ASSERT_EQ(a.fe_work, b.fe_work);
  }
  EXPECT_LT(m.interface().force().z(), 0.0);  // the spheres landed and press on the face
  EXPECT_EQ(ref_engine->clump_positions()[2], engine->clump_positions()[2]);
  EXPECT_EQ(ref_block.solver->displacement(), block.solver->displacement());
  std::ostringstream sa(std::ios::binary), sb(std::ios::binary);
  driver.save(sa);
  m.save(sb);
  EXPECT_EQ(sa.str(), sb.str());
  EXPECT_GT(m.dem_seconds(), 0.0);
  EXPECT_GT(m.fe_seconds(), 0.0);
}

// The observer sees every DEM sub-step and every coupled step; the impulse of
// the interface force over the sub-steps is what the FE steps were handed
// (impulse conservation of the hand-off).
TEST(CoupledModel, ObserverSeesEveryStep) {
  struct Count final : cp::CoupledStepObserver {
    std::int64_t dem = 0, coupled = 0;
    double impulse_dem = 0.0, impulse_fe = 0.0, last_time = 0.0;
    bool monotone = true;
    void dem_step_done(const gr::Engine& e, double dt) override {
      ++dem;
      monotone = monotone && e.time() > last_time;
      last_time = e.time();
      impulse_dem += e.boundary(0).force().z() * dt;
    }
    void coupled_step_done(const cp::CoupledStepReport& r) override {
      ++coupled;
      impulse_fe += r.applied.force.z() * r.applied.window;
    }
  } count;
  Block block(cn::ExtraForceSampling::EndOfStep);
  auto engine = stones();
  cp::CoupledModelOptions o;
  o.substeps = 2;
  cp::CoupledModel m(*engine, *block.solver, "z_max", o);
  m.set_observer(&count);
  m.run_until(0.02);
  EXPECT_EQ(count.coupled, m.step_count());
  EXPECT_EQ(count.dem, 2 * m.step_count());
  EXPECT_TRUE(count.monotone);
  EXPECT_LT(count.impulse_dem, 0.0);  // the spheres press on the face
  EXPECT_NEAR(count.impulse_fe, count.impulse_dem, 1e-12 * std::abs(count.impulse_dem));
}

TEST(CoupledModel, RefusesInconsistentInput) {
  Block block(cn::ExtraForceSampling::EndOfStep);
  auto engine = stones();
  cp::CoupledModelOptions o;
  o.surface_material = 0;  // the stones' E = 5e9 Pa, not the block's
  EXPECT_THROW(cp::CoupledModel(*engine, *block.solver, "z_max", o), std::invalid_argument);
  o.surface_material = 7;
  EXPECT_THROW(cp::CoupledModel(*engine, *block.solver, "z_max", o), std::invalid_argument);
  o.surface_material = -1;
  EXPECT_THROW(cp::CoupledModel(*engine, *block.solver, "no_such_set", o), std::invalid_argument);

  Block two(cn::ExtraForceSampling::EndOfStep, true);
  auto e2 = stones();
  EXPECT_THROW(cp::CoupledModel(*e2, *two.solver, "z_max", o), std::invalid_argument);
  o.surface_block = "nowhere";
  EXPECT_THROW(cp::CoupledModel(*e2, *two.solver, "z_max", o), std::invalid_argument);
  o.surface_block = "stiff";
  cp::CoupledModel m(*e2, *two.solver, "z_max", o);
  EXPECT_EQ(m.surface_elasticity().youngs_modulus, 2 * kE);
  EXPECT_EQ(m.surface_elasticity().poisson_ratio, 0.25);
  EXPECT_THROW((void)cp::CoupledModel(*stones(), *block.solver, "z_max").driver(),
               std::logic_error);
}

}  // namespace
