// Elastic steps (DynamicOptions::elastic_steps, ModelSolverAccess::nonlinear_stays_elastic):
// - the test is sufficient (it never calls a state elastic that the Drucker–Prager
//   update yields) and sharp (it calls elastic what the update keeps elastic, to
//   its 1e-9 margin), from a virgin, a prestressed and a yielded committed state;
// - Newmark with elastic steps follows the evaluated steps to 1e-9 through
//   loading (plastic steps) and unloading (elastic steps);
// - a save while the points are deferred restores bit for bit, and reading the
//   points (output) changes no bit of the trajectory.
#include "fem_box_mesh.hpp"
#include "model_solver_access.hpp"
#include "trackbed/continuum/newmark.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

using namespace trackbed::continuum;
using trackbed::continuum::detail::ModelSolverAccess;
using trackbed::continuum::testing::two_block_model;

namespace {

/// Smooth displacement fields of the box (shear, bending and compression mixed).
Eigen::VectorXd field(const Model& model, int variant) {
  Eigen::VectorXd u(static_cast<Eigen::Index>(model.dof_count()));
  for (std::size_t n = 0; n < model.node_count(); ++n) {
    const Eigen::Vector3d& x = model.mesh().nodes[n];
    const auto i = static_cast<Eigen::Index>(3 * n);
    if (variant == 0) {
      u[i] = 2e-3 * std::sin(3.0 * x.x() + x.z()) * x.z();
      u[i + 1] = 5e-4 * std::cos(2.0 * x.y() + x.x());
      u[i + 2] = -3e-3 * x.z() * x.z() * (1.0 + x.x());
    } else {
      u[i] = 1e-3 * x.z() * (1.0 - x.x());
      u[i + 1] = 2e-4 * std::sin(4.0 * x.x()) * x.z();
      u[i + 2] = 1e-3 * x.z() * std::cos(2.0 * x.x() + 0.5);
    }
  }
  return u;
}

/// True if every Drucker–Prager point of the committed state is elastic.
bool all_elastic(const Model& m) {
  const auto ng = static_cast<std::size_t>(m.gauss_points_per_element());
  const auto& pts = m.material_points();
  for (std::size_t q = 0; q < pts.size(); ++q)
    if (m.mesh().element_block[q / ng] == 1 && pts[q].mode != YieldMode::Elastic) return false;
  return true;
}

struct Verdict {
  bool predicted = false;  ///< nonlinear_stays_elastic from the committed state at u0
  bool elastic = false;    ///< the update at u kept every point elastic
};

/// From a fresh model committed at u0 (evaluated there): the test at u, then the update.
Verdict judge(const Eigen::VectorXd& u0, const Eigen::VectorXd& u) {
  Model m = two_block_model();
  Eigen::VectorXd f;
  m.evaluate(u0, f, nullptr);
  m.commit();
  Verdict v;
  v.predicted = ModelSolverAccess::nonlinear_stays_elastic(m, u);
  m.evaluate(u, f, nullptr);
  m.commit();
  v.elastic = all_elastic(m);
  return v;
}

/// Scale of field `variant` at which the update first yields a point, from u0.
double yield_scale(const Eigen::VectorXd& u0, const Eigen::VectorXd& w) {
  double lo = 0.0, hi = 1.0;
  while (judge(u0, u0 + hi * w).elastic) hi *= 2.0;
  for (int k = 0; k < 50; ++k) {
    const double mid = 0.5 * (lo + hi);
    (judge(u0, u0 + mid * w).elastic ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace

TEST(ElasticSteps, TestIsSufficientAndSharp) {
  const Model ref = two_block_model();
  const Eigen::VectorXd w0 = field(ref, 0), w1 = field(ref, 1);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(w0.size());
  // Committed states: virgin; prestressed (60 % of the way to yield along w1);
  // yielded (twice the first-yield scale along w0, then measured both ways).
  const double a1 = yield_scale(zero, w1);
  const double a0 = yield_scale(zero, w0);
  ASSERT_GT(a0, 0.0);
  ASSERT_GT(a1, 0.0);
  {
    Model m = two_block_model();
    Eigen::VectorXd f;
    m.evaluate(2.0 * a0 * w0, f, nullptr);
    m.commit();
    ASSERT_FALSE(all_elastic(m)) << "the yielded start must have plastic points";
  }
  struct Case {
    Eigen::VectorXd u0, w;
    const char* what;
  };
  const std::vector<Case> cases = {{zero, w0, "virgin, loading"},
                                   {0.6 * a1 * w1, w0, "prestressed, loading"},
                                   {2.0 * a0 * w0, -w0, "yielded, unloading"},
                                   {2.0 * a0 * w0, w1, "yielded, other direction"}};
  for (const auto& c : cases) {
    const double star = yield_scale(c.u0, c.w);
    // Sufficient: wherever the test says elastic, the update stays elastic.
    int predicted = 0;
    for (int k = 1; k <= 40; ++k) {
      const double s = 1.5 * star * k / 40.0;
      const Verdict v = judge(c.u0, c.u0 + s * c.w);
      if (v.predicted) {
        ++predicted;
        EXPECT_TRUE(v.elastic) << c.what << ": predicted elastic at scale " << s
                               << ", the update yields (first yield at " << star << ")";
      }
    }
    // Sharp: elastic up to 0.999 of the first-yield scale (for a yielded start,
    // where star may be 0: loading at once, nothing is predicted).
    if (star > 0.0) {
      EXPECT_TRUE(judge(c.u0, c.u0 + 0.999 * star * c.w).predicted) << c.what;
      EXPECT_GT(predicted, 20) << c.what;
    }
    EXPECT_FALSE(judge(c.u0, c.u0 + 1.001 * star * c.w + 1e-9 * c.w).predicted) << c.what;
  }
}

namespace {

struct CycledRun {
  Eigen::VectorXd u;
  std::vector<MaterialPoint> points;
  int elastic_steps = 0;
  bool deferred_at_split = false;
};

/// The two-block box under a footing pressure cycled 0 -> p -> 0 every 20 steps
/// (dt = 1 ms, no damping). At 80 kPa the Drucker–Prager layer yields near each
/// peak (steps 5-12, 19-21, 27-29, 38-40, 46-49, 58-59) and stays elastic
/// between (37 of 60 steps).
CycledRun cycled_run(bool elastic_steps, int steps, int split_at = -1, bool read_points = false,
                     double pressure = 80e3) {
  Model model = two_block_model();
  std::vector<FaceRef> load_faces;
  for (const auto& f : model.face_set("zmax"))
    if (f.element % 2 == 0) load_faces.push_back(f);
  Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(load_faces, pressure, top);
  auto load = [top](double t, Eigen::VectorXd& f) {
    const double s = std::sin(std::numbers::pi * t / 0.02);
    f = s * s * top;
  };
  DynamicOptions opt;
  opt.newton.modified = true;
  opt.newton.max_iterations = 300;
  opt.newton.residual_tolerance = 1e-12;
  opt.newton.energy_tolerance = 0.0;
  opt.elastic_steps = elastic_steps;
  Newmark nm(model, opt);
  nm.set_load(load);
  nm.initialize();
  CycledRun r;
  bool last_elastic = false;
  for (int s = 0; s < steps; ++s) {
    if (s == split_at) {
      r.deferred_at_split = last_elastic;
      std::stringstream buf;
      nm.write(buf);
      Model fresh = two_block_model();
      Newmark nm2(fresh, opt);
      nm2.set_load(load);
      nm2.read(buf);
      for (int k = s; k < steps; ++k) r.elastic_steps += nm2.step(1e-3).elastic ? 1 : 0;
      r.u = nm2.displacement();
      r.points = fresh.material_points();
      return r;
    }
    const StepReport rep = nm.step(1e-3);
    if (rep.elastic) {
      EXPECT_EQ(rep.iterations, 1) << "step " << s;
      EXPECT_EQ(rep.tangent_iterations, 0) << "step " << s;
    }
    last_elastic = rep.elastic;
    r.elastic_steps += rep.elastic ? 1 : 0;
    if (read_points) (void)model.material_points();
  }
  r.u = nm.displacement();
  r.points = model.material_points();
  return r;
}

}  // namespace

TEST(ElasticSteps, NewmarkAgreesWithEvaluatedSteps) {
  const CycledRun off = cycled_run(false, 60);
  const CycledRun on = cycled_run(true, 60);
  EXPECT_EQ(off.elastic_steps, 0);
  EXPECT_GE(on.elastic_steps, 30) << "the steps between the peaks are elastic";
  EXPECT_LE(on.elastic_steps, 45) << "the peaks yield";
  double eq_max = 0.0, smax = 0.0;
  for (const auto& p : off.points) {
    eq_max = std::max(eq_max, p.eq_plastic_strain);
    smax = std::max(smax, p.stress.cwiseAbs().maxCoeff());
  }
  ASSERT_GT(eq_max, 1e-5) << "the load must yield the layer";
  EXPECT_LT((on.u - off.u).cwiseAbs().maxCoeff(), 1e-9 * off.u.cwiseAbs().maxCoeff());
  for (std::size_t q = 0; q < off.points.size(); ++q) {
    EXPECT_LT((on.points[q].stress - off.points[q].stress).cwiseAbs().maxCoeff(), 1e-9 * smax) << q;
    EXPECT_LT(std::abs(on.points[q].eq_plastic_strain - off.points[q].eq_plastic_strain),
              1e-9 * eq_max)
        << q;
    EXPECT_EQ(on.points[q].mode, off.points[q].mode) << q;
  }
}

TEST(ElasticSteps, SaveWhileDeferredRestoresBitExactAndReadingChangesNothing) {
  const CycledRun plain = cycled_run(true, 60);
  const CycledRun read = cycled_run(true, 60, -1, true);
  EXPECT_TRUE((plain.u.array() == read.u.array()).all()) << "reading the points moved the run";
  // A split in an elastic stretch (steps 30-37): the last step before it was
  // elastic, so the points are deferred when saved; and one after a plastic step.
  const CycledRun split = cycled_run(true, 60, 36);
  EXPECT_TRUE(split.deferred_at_split) << "the save must fall in a deferred state";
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
  EXPECT_EQ(plain.elastic_steps, read.elastic_steps);
  const CycledRun after_plastic = cycled_run(true, 60, 41);
  EXPECT_FALSE(after_plastic.deferred_at_split);
  EXPECT_TRUE((plain.u.array() == after_plastic.u.array()).all());
}
