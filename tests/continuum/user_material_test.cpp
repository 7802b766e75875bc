// User constitutive laws in the Model's own element loop (material.hpp): a
// Lame-parametrised elastic law, as a value type and as a ConstitutiveLaw
// subclass, against the built-in LinearElastic of the same constants; a law
// with history (its internal variable in MaterialPoint::eq_plastic_strain)
// through Newmark::write/read, bit-exact and against a brute-force replay of
// its rule; the handle's checks.
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/material.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <vector>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;
using trackbed::continuum::testing::fix_box_rollers;

namespace {

/// Linear isotropic elasticity by the Lame constants, with the per-point
/// protocol only: no Lame constants declared, so every tangent enters as B^T D B.
struct LameElastic {
  double lambda = 0.0;  ///< [Pa]
  double mu = 0.0;      ///< [Pa]
  [[nodiscard]] Tangent elasticity() const {
    Tangent d = Tangent::Zero();
    d.topLeftCorner<3, 3>().setConstant(lambda);
    d.diagonal() += mu * (Voigt() << 2, 2, 2, 1, 1, 1).finished();
    return d;
  }
  void update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
              Tangent& tangent) const {
    tangent = elasticity();
    out = old;
    out.strain = strain;
    out.stress = old.stress + tangent * (strain - old.strain);
  }
  [[nodiscard]] bool symmetric_tangent() const { return true; }
  [[nodiscard]] bool is_linear() const { return true; }
  [[nodiscard]] LinearElastic builtin() const {
    return {mu * (3 * lambda + 2 * mu) / (lambda + mu), lambda / (2 * (lambda + mu))};
  }
};

/// The same law as a ConstitutiveLaw subclass (the batch interface directly).
class LameElasticLaw final : public ConstitutiveLaw {
 public:
  explicit LameElasticLaw(LameElastic law) : law_(law) {}
  void validate() const override {
    if (!(law_.mu > 0.0)) throw std::invalid_argument("LameElasticLaw: mu must be > 0");
  }
  [[nodiscard]] Tangent elasticity() const override { return law_.elasticity(); }
  [[nodiscard]] bool symmetric_tangent() const override { return true; }
  [[nodiscard]] bool is_linear() const override { return true; }
  [[nodiscard]] std::optional<LameConstants> lame_constants() const override {
    return std::nullopt;
  }
  void update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                     std::span<MaterialPoint> out, std::span<Tangent> tangent) const override {
    Tangent d;
    for (std::size_t q = 0; q < strain.size(); ++q)
      law_.update(strain[q], old[q], out[q], tangent.empty() ? d : tangent[q]);
  }

 private:
  LameElastic law_;
};

/// Elasticity that stiffens with the largest strain a point has seen:
/// sigma = sigma_n + (1 + alpha kappa_n) D_e (eps - eps_n), kappa = max(kappa_n,
/// ||eps||_2), kappa kept in eq_plastic_strain. Within a step the stiffness is
/// that of the committed kappa_n, so the tangent is exact; across steps the
/// history changes the response: a restore that lost kappa would show.
struct PeakStiffening {
  double youngs_modulus = 0.0;  ///< [Pa]
  double poisson_ratio = 0.0;   ///< [-]
  double alpha = 0.0;           ///< stiffening per unit peak strain [-]
  [[nodiscard]] Tangent elasticity() const {
    return isotropic_elasticity(youngs_modulus, poisson_ratio);
  }
  void update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
              Tangent& tangent) const {
    tangent = (1.0 + alpha * old.eq_plastic_strain) * elasticity();
    out = old;
    out.strain = strain;
    out.stress = old.stress + tangent * (strain - old.strain);
    out.eq_plastic_strain = std::max(old.eq_plastic_strain, strain.norm());
  }
  void validate() const {
    if (!(alpha >= 0.0))
      throw std::invalid_argument("PeakStiffening: alpha must be >= 0, got a negative value");
  }
  [[nodiscard]] bool symmetric_tangent() const { return true; }
};

/// Static solve of a 2 x 2 x 2 block, bottom fixed, top sheared and pressed.
Eigen::VectorXd block_solve(const Material& material) {
  Model model(box_mesh(2, 2, 2, 1.0, 1.0, 1.0), {Region{material, 2000.0}});
  model.fix_node_set("zmin", {true, true, true});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_traction(model.face_set("zmax"), Eigen::Vector3d(5e3, 2e3, -1e4), f);
  StaticSolver solver(model);
  solver.solve(f);
  return solver.displacement();
}

}  // namespace

TEST(UserMaterial, LameLawSolvesLikeLinearElastic) {
  const LameElastic law{2.0e7, 1.5e7};
  const Eigen::VectorXd u_builtin = block_solve(law.builtin());
  const Eigen::VectorXd u_value = block_solve(law);
  const Eigen::VectorXd u_class = block_solve(Material(LameElasticLaw(law)));
  ASSERT_GT(u_builtin.norm(), 1e-5);
  EXPECT_LT((u_value - u_builtin).norm(), 1e-12 * u_builtin.norm());
  // The subclass and the value law run the same arithmetic.
  EXPECT_TRUE((u_class.array() == u_value.array()).all());
}

TEST(UserMaterial, TangentOfGeneralPathEqualsClosedForm) {
  // A strained, partly yielded state is not needed: the user law's B^T D B
  // stiffness against the closed form of the built-in law, entry by entry.
  const LameElastic law{2.0e7, 1.5e7};
  Model mine(box_mesh(2, 1, 1, 1.0, 0.5, 0.5), {Region{law, 0.0}});
  Model theirs(box_mesh(2, 1, 1, 1.0, 0.5, 0.5), {Region{law.builtin(), 0.0}});
  Eigen::VectorXd u =
      Eigen::VectorXd::LinSpaced(static_cast<Eigen::Index>(mine.dof_count()), -1e-3, 2e-3);
  Eigen::VectorXd f_mine, f_theirs;
  SparseMatrix k_mine, k_theirs;
  mine.evaluate(u, f_mine, &k_mine);
  theirs.evaluate(u, f_theirs, &k_theirs);
  EXPECT_LT((f_mine - f_theirs).norm(), 1e-12 * f_theirs.norm());
  EXPECT_LT(Eigen::MatrixXd(k_mine - k_theirs).norm(), 1e-12 * Eigen::MatrixXd(k_theirs).norm());
  EXPECT_LT(Eigen::MatrixXd(mine.elastic_stiffness() - theirs.elastic_stiffness()).norm(),
            1e-12 * Eigen::MatrixXd(theirs.elastic_stiffness()).norm());
}

TEST(UserMaterial, HistoryStateSurvivesWriteRead) {
  const PeakStiffening law{25e6, 0.3, 200.0};
  auto make = [&](const Material& m) {
    Model model(box_mesh(2, 1, 2, 1.0, 0.25, 0.5), {Region{m, 2000.0}});
    fix_box_rollers(model);
    return model;
  };
  Model model = make(law);
  Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(model.face_set("zmax"), 200e3, top);
  DynamicOptions opt;
  opt.newton.modified = false;
  // A load that rises and falls: kappa keeps the peak.
  auto load = [top](double t, Eigen::VectorXd& f) {
    f = (t < 0.01 ? t / 0.01 : std::max(0.0, 2.0 - t / 0.01)) * top;
  };
  constexpr int kSteps = 16, kSplit = 9;
  Newmark nm(model, opt);
  nm.set_load(load);
  nm.initialize();
  std::vector<double> peak(model.material_points().size(), 0.0);
  std::stringstream buf;
  for (int s = 0; s < kSteps; ++s) {
    if (s == kSplit) nm.write(buf);
    nm.step(1e-3);
    const auto& pts = model.material_points();
    for (std::size_t q = 0; q < pts.size(); ++q) peak[q] = std::max(peak[q], pts[q].strain.norm());
  }
  // Brute force: kappa is the largest committed strain norm seen, exactly.
  const auto& pts = model.material_points();
  double kappa_max = 0.0;
  for (std::size_t q = 0; q < pts.size(); ++q) {
    ASSERT_EQ(pts[q].eq_plastic_strain, peak[q]) << "point " << q;
    kappa_max = std::max(kappa_max, peak[q]);
  }
  ASSERT_GT(kappa_max, 1e-4);
  const bool fell = std::any_of(pts.begin(), pts.end(), [&](const MaterialPoint& p) {
    return p.strain.norm() < 0.9 * p.eq_plastic_strain;
  });
  ASSERT_TRUE(fell) << "the load must fall from its peak";

  Model fresh = make(law);
  Newmark nm2(fresh, opt);
  nm2.set_load(load);
  nm2.read(buf);
  for (int s = kSplit; s < kSteps; ++s) nm2.step(1e-3);
  EXPECT_TRUE((nm2.displacement().array() == nm.displacement().array()).all());
  const auto& back = fresh.material_points();
  ASSERT_EQ(back.size(), pts.size());
  for (std::size_t q = 0; q < pts.size(); ++q) {
    ASSERT_EQ(back[q].eq_plastic_strain, pts[q].eq_plastic_strain) << "point " << q;
    ASSERT_TRUE((back[q].stress.array() == pts[q].stress.array()).all()) << "point " << q;
  }

  // The history matters: without it (alpha = 0) the response differs.
  Model plain = make(PeakStiffening{25e6, 0.3, 0.0});
  Newmark nm3(plain, opt);
  nm3.set_load(load);
  nm3.initialize();
  for (int s = 0; s < kSteps; ++s) nm3.step(1e-3);
  EXPECT_GT((nm3.displacement() - nm.displacement()).norm(), 1e-3 * nm.displacement().norm());
}

TEST(UserMaterial, HandleChecksAndTarget) {
  EXPECT_THROW(Material(std::shared_ptr<const ConstitutiveLaw>()), std::invalid_argument);
  // The Model validates a user law at construction with the law's own message.
  try {
    Model m(box_mesh(1, 1, 1, 1.0, 1.0, 1.0), {Region{PeakStiffening{25e6, 0.3, -1.0}, 0.0}});
    FAIL() << "a bad user law must be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("PeakStiffening: alpha"), std::string::npos) << e.what();
  }
  const Material dp = DruckerPrager{25e6, 0.3, 10e3, 0.2, 0.1};
  ASSERT_NE(dp.target<DruckerPrager>(), nullptr);
  EXPECT_EQ(dp.target<DruckerPrager>()->cohesion, 10e3);
  EXPECT_EQ(dp.target<LinearElastic>(), nullptr);
  EXPECT_FALSE(is_linear(dp));
  EXPECT_FALSE(symmetric_tangent(dp));
  const Material user = LameElastic{2e7, 1.5e7};
  EXPECT_TRUE(is_linear(user));
  EXPECT_EQ(user.target<LameElastic>()->mu, 1.5e7);
  const Material sub(LameElasticLaw(LameElastic{2e7, 1.5e7}));
  EXPECT_NE(sub.target<LameElasticLaw>(), nullptr);
  // Defaults of a law with the bare protocol: nonlinear, non-symmetric, no Lame constants.
  struct Bare {
    [[nodiscard]] Tangent elasticity() const { return isotropic_elasticity(1e6, 0.2); }
    void update(const Voigt&, const MaterialPoint& old, MaterialPoint& out, Tangent& t) const {
      out = old;
      t = elasticity();
    }
  };
  const Material bare = Bare{};
  EXPECT_FALSE(bare.law().is_linear());
  EXPECT_FALSE(bare.law().symmetric_tangent());
  EXPECT_FALSE(bare.law().lame_constants().has_value());
  EXPECT_NO_THROW(bare.law().validate());
}
