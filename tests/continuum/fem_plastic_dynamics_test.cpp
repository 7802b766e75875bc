// Plastic dynamics: full Newton (consistent tangent) and modified Newton
// (reused elastic factorisation) reach the same solution; non-associated flow
// (non-symmetric tangent, SparseLU) converges; save/restore of the plastic
// state is bit-exact.
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/newmark.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>
#include <sstream>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

struct PlasticRun {
  Eigen::VectorXd u;
  double eq_max = 0.0;
  int iterations = 0;
};

PlasticRun plastic_run(bool modified, double psi_deg, int steps, int split = -1) {
  const double deg = std::numbers::pi / 180.0;
  const DruckerPrager soil{25e6, 0.3, 10e3, 15 * deg, psi_deg * deg};
  auto make = [&] {
    Model model(box_mesh(2, 1, 2, 1.0, 0.25, 0.5), {Region{soil, 2000.0}});
    trackbed::continuum::testing::fix_box_rollers(model);
    return model;
  };
  Model model = make();
  // Pressure on the left half of the top: a footing that yields the soil.
  std::vector<FaceRef> load_faces;
  for (const auto& f : model.face_set("zmax"))
    if (f.element % 2 == 0) load_faces.push_back(f);
  Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(load_faces, 150e3, top);
  DynamicOptions opt;
  opt.newton.modified = modified;
  opt.newton.max_iterations = 200;
  opt.newton.residual_tolerance = 1e-10;
  opt.newton.energy_tolerance = 0.0;
  auto load = [top](double t, Eigen::VectorXd& f) { f = std::min(1.0, t / 0.01) * top; };
  Newmark nm(model, opt);
  nm.set_load(load);
  nm.initialize();
  PlasticRun r;
  for (int s = 0; s < steps; ++s) {
    if (s == split) {
      std::stringstream buf;
      nm.write(buf);
      Model fresh = make();
      Newmark nm2(fresh, opt);
      nm2.set_load(load);
      nm2.read(buf);
      for (int k = s; k < steps; ++k) r.iterations += nm2.step(1e-3).iterations;
      r.u = nm2.displacement();
      for (const auto& p : fresh.material_points())
        r.eq_max = std::max(r.eq_max, p.eq_plastic_strain);
      return r;
    }
    r.iterations += nm.step(1e-3).iterations;
  }
  r.u = nm.displacement();
  for (const auto& p : model.material_points()) r.eq_max = std::max(r.eq_max, p.eq_plastic_strain);
  return r;
}

}  // namespace

TEST(PlasticNewmark, FullAndModifiedNewtonAgree) {
  const PlasticRun full = plastic_run(false, 15.0, 20);
  const PlasticRun mod = plastic_run(true, 15.0, 20);
  EXPECT_GT(full.eq_max, 1e-4) << "the load must yield the soil";
  EXPECT_LT((full.u - mod.u).norm(), 1e-6 * full.u.norm());
  EXPECT_NEAR(full.eq_max, mod.eq_max, 1e-5 * full.eq_max);
  EXPECT_GT(mod.iterations, full.iterations);  // modified Newton converges linearly
}

TEST(PlasticNewmark, NonAssociatedFlowConvergesAndRestoresBitExact) {
  const PlasticRun plain = plastic_run(false, 0.0, 16);
  const PlasticRun split = plastic_run(false, 0.0, 16, 8);
  EXPECT_GT(plain.eq_max, 1e-4);
  EXPECT_TRUE((plain.u.array() == split.u.array()).all());
  EXPECT_EQ(plain.eq_max, split.eq_max);
}
