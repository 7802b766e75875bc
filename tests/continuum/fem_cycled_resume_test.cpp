// Save/restore of a cycled plastic run (Newmark::write/read, the FE state
// stream TBFEMST5):
// - a save in an unloading stretch and one just after a plastic step restore
//   bit for bit, and reading the points (output) changes no bit of the
//   trajectory;
// - a state of the previous format (TBFEMST4, with the held Gauss states of the
//   removed elastic-step certificate, issue 19 §4) is refused with the fix.
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/newmark.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

using namespace trackbed::continuum;
using trackbed::continuum::testing::two_block_model;

namespace {

struct CycledRun {
  Eigen::VectorXd u;
  std::vector<MaterialPoint> points;
};

/// The cycled footing load of the two-block box: 0 -> p -> 0 every 20 steps.
Eigen::VectorXd footing_load(Model& model, double pressure) {
  std::vector<FaceRef> load_faces;
  for (const auto& f : model.face_set("zmax"))
    if (f.element % 2 == 0) load_faces.push_back(f);
  Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(load_faces, pressure, top);
  return top;
}

DynamicOptions cycled_options() {
  DynamicOptions opt;
  opt.newton.modified = true;
  opt.newton.max_iterations = 300;
  opt.newton.residual_tolerance = 1e-12;
  opt.newton.energy_tolerance = 0.0;
  return opt;
}

/// The two-block box under a footing pressure cycled 0 -> p -> 0 every 20 steps
/// (dt = 1 ms, no damping). At 80 kPa the Drucker–Prager layer yields near each
/// peak (steps 5-12, 19-21, 27-29, 38-40, 46-49, 58-59) and unloads elastically
/// between. `split_at`: the step at which the state is written and read into a
/// fresh model and solver, which finish the run.
CycledRun cycled_run(int steps, int split_at = -1, bool read_points = false,
                     double pressure = 80e3) {
  Model model = two_block_model();
  const Eigen::VectorXd top = footing_load(model, pressure);
  auto load = [top](double t, Eigen::VectorXd& f) {
    const double s = std::sin(std::numbers::pi * t / 0.02);
    f = s * s * top;
  };
  const DynamicOptions opt = cycled_options();
  Newmark nm(model, opt);
  nm.set_load(load);
  nm.initialize();
  CycledRun r;
  for (int s = 0; s < steps; ++s) {
    if (s == split_at) {
      std::stringstream buf;
      nm.write(buf);
      Model fresh = two_block_model();
      Newmark nm2(fresh, opt);
      nm2.set_load(load);
      nm2.read(buf);
      for (int k = s; k < steps; ++k) (void)nm2.step(1e-3);
      r.u = nm2.displacement();
      r.points = fresh.material_points();
      return r;
    }
    (void)nm.step(1e-3);
    if (read_points) (void)model.material_points();
  }
  r.u = nm.displacement();
  r.points = model.material_points();
  return r;
}

}  // namespace

TEST(CycledResume, SaveRestoresBitExactAndReadingChangesNothing) {
  const CycledRun plain = cycled_run(60);
  const CycledRun read = cycled_run(60, -1, true);
  EXPECT_TRUE((plain.u.array() == read.u.array()).all()) << "reading the points moved the run";
  double eq_max = 0.0;
  for (const auto& p : plain.points) eq_max = std::max(eq_max, p.eq_plastic_strain);
  ASSERT_GT(eq_max, 1e-5) << "the load must yield the layer";
  // A split in an unloading stretch (steps 30-37) and one after a plastic step.
  const CycledRun split = cycled_run(60, 36);
  EXPECT_TRUE((plain.u.array() == split.u.array()).all());
  ASSERT_EQ(plain.points.size(), split.points.size());
  // The Drucker–Prager points bit for bit; the linear elements' (deferred by the
  // split evaluation, computed when read from whichever state was last
  // materialised) to rounding.
  double smax = 0.0;
  for (const auto& p : plain.points) smax = std::max(smax, p.stress.cwiseAbs().maxCoeff());
  const std::size_t linear_points = 2 * 27;  // elements 0 and 1 (block 0)
  for (std::size_t q = 0; q < plain.points.size(); ++q) {
    if (q < linear_points) {
      EXPECT_LT((plain.points[q].stress - split.points[q].stress).cwiseAbs().maxCoeff(),
                1e-12 * smax)
          << q;
    } else {
      EXPECT_TRUE((plain.points[q].stress.array() == split.points[q].stress.array()).all()) << q;
    }
    EXPECT_EQ(plain.points[q].eq_plastic_strain, split.points[q].eq_plastic_strain) << q;
  }
  const CycledRun after_plastic = cycled_run(60, 41);
  EXPECT_TRUE((plain.u.array() == after_plastic.u.array()).all());
}

TEST(CycledResume, StateOfTheCertificateFormatIsRefusedWithTheFix) {
  Model model = two_block_model();
  const DynamicOptions opt = cycled_options();
  Newmark nm(model, opt);
  nm.initialize();
  (void)nm.step(1e-3);
  std::stringstream buf;
  nm.write(buf);
  std::string bytes = buf.str();
  ASSERT_EQ(bytes.substr(0, 8), "TBFEMST5");
  bytes[7] = '4';
  std::istringstream old(bytes);
  Model fresh = two_block_model();
  Newmark nm2(fresh, opt);
  try {
    nm2.read(old);
    FAIL() << "a TBFEMST4 state was read";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("FE state"), std::string::npos) << what;
    EXPECT_NE(what.find("TBFEMST4"), std::string::npos) << what;
    EXPECT_NE(what.find("rerun without --resume"), std::string::npos) << what;
  }
}
