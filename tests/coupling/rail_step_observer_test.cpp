// The rail on DEM sleepers driven from a coupled model's steps
// (coupling/rail_step_observer.hpp): on a tiny coupled model (three stones on a
// hex20 block, coupled_model_test.cpp's) with the Winkler test bed's sleepers
// (winkler_sleepers.hpp) as further boundaries of its engine, the rail and the
// sleepers take the same numbers, bit for bit, as the test bed's own
// Engine::step(n, hook) loop, on which the rail is verified: the sleepers' poses
// are complete where the observer advances the rail. The second observer sees
// every step; a rail out of step with the engine is refused.
#include "trackbed/coupling/rail_step_observer.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/coupling/coupled_model.hpp"
#include "trackbed/granular/engine.hpp"
#include "winkler_sleepers.hpp"

namespace {

namespace cn = trackbed::continuum;
namespace gr = trackbed::granular;
namespace cp = trackbed::coupling;

constexpr double kR = 0.0175;  // sphere radius [m]
constexpr double kG = 9.81;    // [m/s^2]
constexpr double kE = 5e7;     // block E [Pa]
constexpr double kDt = 1e-5;   // the DEM step [s]

// coupled_model_test.cpp's block: hex20, 0.25 x 0.25 x 0.1 m, top at z = 0, bottom fixed.
struct Block {
  std::unique_ptr<cn::Model> model;
  std::unique_ptr<cn::Newmark> solver;
  Block() {
    cn::BoxMeshSpec spec;
    spec.lengths = Eigen::Vector3d(0.25, 0.25, 0.1);
    spec.nx = spec.ny = 2;
    spec.nz = 1;
    spec.origin = Eigen::Vector3d(0.0, 0.0, -0.1);
    std::vector<cn::Region> regions{{cn::LinearElastic{kE, 0.3}, 2000.0}};
    model = std::make_unique<cn::Model>(cn::make_box_mesh(spec), regions);
    model->fix_node_set("z_min", {true, true, true});
    cn::DynamicOptions opt;
    opt.damping.mass = 300.0;
    solver = std::make_unique<cn::Newmark>(*model, opt);
    solver->initialize(0.0);
  }
};

// Three stones dropped onto the block.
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

// Five sleepers and three extension seats each side, 4 m across from the stones.
cp::SleeperLayout rail_layout() {
  cp::SleeperLayout l;
  l.sleepers = 5;
  l.elements_per_span = 4;
  l.end_seats = 3;
  l.time_step = kDt;
  return l;
}
const Eigen::Vector3d kOrigin(0.0, 4.0, 0.0);
std::vector<cp::WheelLoad> wheels() {
  return {cp::WheelLoad::rolling(-1.0, 30.0, 75e3), cp::WheelLoad::rolling(-2.5, 30.0, 75e3)};
}

// Counts the steps forwarded to it.
struct Count final : cp::CoupledStepObserver {
  std::int64_t dem = 0, coupled = 0;
  double last_time = 0.0;
  void dem_step_done(const gr::Engine& e, double) override {
    ++dem;
    last_time = e.time();
  }
  void coupled_step_done(const cp::CoupledStepReport&) override { ++coupled; }
};

}  // namespace

TEST(RailStepObserver, DrivesTheRailAsTheTestBedsStepLoop) {
  cn::SleeperSupport bed;
  bed.damping = 2e5;
  Block block;
  auto engine = stones();
  cp::SleeperLayout layout = rail_layout();
  const cp::testing::WinklerBed sleepers =
      cp::testing::add_winkler_sleepers(*engine, bed, layout, kG, 0.75, kOrigin);
  cp::CoupledModelOptions o;
  o.substeps = 4;
  o.dem_time_step = kDt;
  cp::CoupledModel model(*engine, *block.solver, "z_max", o);
  model.start();
  ASSERT_EQ(engine->time_step(), kDt);
  cp::RailOnSleepers rail(cn::RailSection{}, cn::RailPad{}, layout, sleepers.sleepers, wheels(),
                          engine->time());
  Count count;
  cp::RailStepObserver observer(rail, &count);
  EXPECT_EQ(observer.next(), &count);
  model.set_observer(&observer);
  model.run_until(0.02);  // 500 FE steps of 4 DEM steps

  EXPECT_EQ(count.coupled, model.step_count());
  EXPECT_EQ(count.dem, 4 * model.step_count());
  EXPECT_EQ(count.last_time, engine->time());
  EXPECT_EQ(rail.time(), engine->time());
  EXPECT_GT(rail.energies().wheel_work, 0.0);

  // The test bed alone, the same sleepers and rail, its own step loop.
  cp::testing::WinklerSleepers alone(cn::RailPad{}, bed, rail_layout(), kG, wheels(), 0.75,
                                     kOrigin);
  alone.step(count.dem);
  EXPECT_EQ(alone.rail->time(), rail.time());
  EXPECT_EQ(alone.rail->displacement(), rail.displacement());
  EXPECT_EQ(alone.rail->velocity(), rail.velocity());
  EXPECT_EQ(alone.rail->rail_seat_forces(), rail.rail_seat_forces());
  EXPECT_EQ(alone.rail->end_seat_forces(), rail.end_seat_forces());
  for (int j = 0; j < 5; ++j) {
    EXPECT_EQ(alone.sleepers[j]->pose().position, sleepers.sleepers[j]->pose().position);
    EXPECT_EQ(alone.sleepers[j]->pose().velocity, sleepers.sleepers[j]->pose().velocity);
  }
  EXPECT_GT(rail.rail_seat_forces().maxCoeff(), 1e3);  // the wheels are on the section
}

TEST(RailStepObserver, RefusesARailOutOfStepWithTheEngine) {
  cn::SleeperSupport bed;
  Block block;
  auto engine = stones();
  cp::SleeperLayout layout = rail_layout();
  const cp::testing::WinklerBed sleepers =
      cp::testing::add_winkler_sleepers(*engine, bed, layout, kG, 0.75, kOrigin);
  cp::CoupledModelOptions o;
  o.substeps = 4;
  o.dem_time_step = kDt;
  cp::CoupledModel model(*engine, *block.solver, "z_max", o);
  model.start();
  cp::RailOnSleepers rail(cn::RailSection{}, cn::RailPad{}, layout, sleepers.sleepers, wheels(),
                          0.5);  // not the engine's t = 0
  cp::RailStepObserver observer(rail);
  model.set_observer(&observer);
  try {
    model.step();
    FAIL() << "expected std::logic_error";
  } catch (const std::logic_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("the rail is at t = 0.5 s"), std::string::npos) << m;
    EXPECT_NE(m.find("ended at t = 1e-05 s"), std::string::npos) << m;
  }
}
