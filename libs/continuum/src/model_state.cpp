// Model material-point state: commit/revert, deferred and held points, elastic certificates.
#include "trackbed/continuum/model.hpp"

#include "model_internal.hpp"

#include <fmt/format.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace trackbed::continuum {

using model_detail::kMinParallelElements;
using model_detail::Mat3x20;
using model_detail::RuleTable;
using model_detail::table27;
using model_detail::table8;
using model_detail::Vec60;

namespace {

/// Drucker–Prager yield function f = sqrt(J2) + eta p - xi c at a stress, with the
/// scale of its terms (as DruckerPrager::update forms both).
struct YieldValue {
  double f = 0.0;      ///< [Pa]
  double scale = 0.0;  ///< max(|xi c|, |eta p|, sqrt(J2)) [Pa]
};
inline YieldValue yield_value(const Voigt& stress, const DruckerPrager& dp,
                              const DruckerPrager::Constants& cst) {
  const double p = mean_stress(stress), q = sqrt_j2(stress);
  return {q + cst.eta * p - cst.xi * dp.cohesion,
          std::max({std::abs(cst.xi * dp.cohesion), std::abs(cst.eta * p), q, 1e-300})};
}

/// True if every point's trial stress from its committed state, for element
/// displacement ue, lies strictly inside the Drucker–Prager cone. The gradients
/// as (U dN/dxi^T) J^-1 (jinv: J^-1 per point, column-major): 9 stored values a
/// point instead of dN/dx's 60, and one product for all points' natural gradients.
template <std::size_t NG>
bool trial_inside_cone(const RuleTable<NG>& rule, const Vec60& ue, const double* jinv,
                       const MaterialPoint* committed, const DruckerPrager& dp,
                       const DruckerPrager::Constants& cst) {
  const Eigen::Map<const Mat3x20> u(ue.data());
  const Eigen::Matrix<double, 3, 3 * static_cast<int>(NG)> g = u.lazyProduct(rule.dnt);
  const double mu = cst.shear, lambda = cst.bulk - 2.0 / 3.0 * cst.shear;
  for (std::size_t q = 0; q < NG; ++q) {
    const Eigen::Map<const Eigen::Matrix3d> ji(jinv + 9 * q);
    const Eigen::Matrix3d h =
        g.template middleCols<3>(3 * static_cast<Eigen::Index>(q)).lazyProduct(ji.transpose());
    const MaterialPoint& c = committed[q];
    Voigt de;
    de << h(0, 0), h(1, 1), h(2, 2), h(0, 1) + h(1, 0), h(1, 2) + h(2, 1), h(0, 2) + h(2, 0);
    de -= c.strain;
    const double tr = de[0] + de[1] + de[2];
    Voigt trial = c.stress;
    for (int i = 0; i < 3; ++i) {
      trial[i] += lambda * tr + 2.0 * mu * de[i];
      trial[i + 3] += mu * de[i + 3];
    }
    const YieldValue y = yield_value(trial, dp, cst);
    if (!(y.f < -1e-9 * y.scale)) return false;
  }
  return true;
}

/// The Drucker–Prager law of a region (nullptr for any other law) and its
/// constants (computed once per call: they take trigonometry).
struct RegionCone {
  const DruckerPrager* law = nullptr;
  DruckerPrager::Constants constants;
};
std::vector<RegionCone> region_cones(const std::vector<Region>& regions) {
  std::vector<RegionCone> c(regions.size());
  for (std::size_t r = 0; r < regions.size(); ++r)
    if (const auto* dp = regions[r].material.target<DruckerPrager>()) c[r] = {dp, dp->constants()};
  return c;
}

}  // namespace

void Model::note_nonlinear_trial(const Eigen::VectorXd& u) {
  trial_evaluated_ = true;
  nl_trial_in_sync_ = false;
  trial_nl_u_ = u;
}

void Model::commit() {
  view_ready_ = false;
  if (trial_evaluated_) {
    // The trial states come from an evaluation at trial_nl_u_ (from the held
    // states, which gives the deferred ones' trial stress): they are the state.
    committed_nl_u_.swap(trial_nl_u_);
    nl_deferred_ = false;
    radii_ready_ = false;
    trial_evaluated_ = false;
  }
  if (!(deferred_ && linear_in_sync_)) {
    committed_ = trial_;
    linear_in_sync_ = true;
    nl_trial_in_sync_ = true;
    return;
  }
  const auto ng = static_cast<std::ptrdiff_t>(gauss_per_element_);
  if (!nl_trial_in_sync_)
    for (const auto e : nonlinear_elements_)
      std::copy_n(trial_.begin() + e * ng, ng, committed_.begin() + e * ng);
  nl_trial_in_sync_ = true;
}

void Model::revert() {
  trial_evaluated_ = false;
  if (!(deferred_ && linear_in_sync_)) {
    trial_ = committed_;
    linear_in_sync_ = true;
    nl_trial_in_sync_ = true;
    return;
  }
  const auto ng = static_cast<std::ptrdiff_t>(gauss_per_element_);
  if (!nl_trial_in_sync_)
    for (const auto e : nonlinear_elements_)
      std::copy_n(committed_.begin() + e * ng, ng, trial_.begin() + e * ng);
  nl_trial_in_sync_ = true;
}

void Model::defer_linear_points(const Eigen::VectorXd& u) {
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::defer_linear_points: u must have dof_count() entries");
  build_linear_split();
  deferred_u_ = u;
  deferred_ = !linear_colours_.empty();
}

void Model::materialize_linear_points() const {
  if (!deferred_) return;
  deferred_ = false;
  // The linear elements' states at deferred_u_ from their committed ones
  // (exact for linear elasticity whatever committed state they start from).
  Eigen::VectorXd f;
  evaluate_elements(linear_colours_, deferred_u_, f, nullptr, true);
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  for (const auto& elems : linear_colours_)
    for (const auto e : elems) {
      const std::size_t b = static_cast<std::size_t>(e) * ng;
      std::copy(trial_.begin() + static_cast<std::ptrdiff_t>(b),
                trial_.begin() + static_cast<std::ptrdiff_t>(b + ng),
                committed_.begin() + static_cast<std::ptrdiff_t>(b));
    }
  // Before: the linear elements' trial states equal their committed ones,
  // or (not in sync) some other trial state; now both are the new state.
  linear_in_sync_ = true;
}

const std::vector<MaterialPoint>& Model::material_points() const {
  materialize_linear_points();
  if (!nl_deferred_) return committed_;
  if (!view_ready_) {
    deferred_view_ = committed_;
    deferred_nonlinear_points(deferred_view_);
    view_ready_ = true;
  }
  return deferred_view_;
}

std::vector<MaterialPoint>& Model::material_points_mutable() {
  materialize_linear_points();
  settle_nonlinear_points();
  forget_nonlinear_anchor();
  linear_in_sync_ = false;
  nl_trial_in_sync_ = false;
  return committed_;
}

const std::vector<MaterialPoint>& Model::held_points() const {
  materialize_linear_points();
  return committed_;
}

void Model::restore_held_points(const std::vector<MaterialPoint>& points, const Eigen::VectorXd& at,
                                const Eigen::VectorXd& u) {
  const auto ndof = static_cast<Eigen::Index>(dof_count());
  if (points.size() != committed_.size() || (at.size() != 0 && at.size() != ndof) ||
      u.size() != ndof)
    throw std::invalid_argument(fmt::format(
        "Model::restore_held_points: {} points and displacements of {} and {} entries for a "
        "model of {} points and {} DOFs",
        points.size(), at.size(), u.size(), committed_.size(), ndof));
  materialize_linear_points();
  committed_ = points;
  trial_ = points;
  linear_in_sync_ = true;
  nl_trial_in_sync_ = true;
  forget_nonlinear_anchor();
  committed_nl_u_ = at;
  if (at.size() != 0 && at != u) {
    nl_deferred_ = true;
    nl_deferred_u_ = u;
  }
}

void Model::deferred_nonlinear_points(std::vector<MaterialPoint>& out) const {
  // An evaluation at the deferred displacement from the committed states: every
  // point takes the elastic branch (nonlinear_stays_elastic() held there).
  Eigen::VectorXd f;
  evaluate_elements(nonlinear_colours_, nl_deferred_u_, f, nullptr, false, out.data());
}

void Model::settle_nonlinear_points() {
  if (!nl_deferred_) return;
  std::vector<MaterialPoint> pts = committed_;
  deferred_nonlinear_points(pts);
  const auto ng = static_cast<std::ptrdiff_t>(gauss_per_element_);
  for (const auto e : nonlinear_elements_) {
    std::copy_n(pts.begin() + e * ng, ng, committed_.begin() + e * ng);
    if (!trial_evaluated_) std::copy_n(pts.begin() + e * ng, ng, trial_.begin() + e * ng);
  }
  committed_nl_u_ = nl_deferred_u_;
  nl_deferred_ = false;
  radii_ready_ = false;
  view_ready_ = false;
}

void Model::forget_nonlinear_anchor() {
  committed_nl_u_.resize(0);
  nl_deferred_ = false;
  trial_evaluated_ = false;
  radii_ready_ = false;
  view_ready_ = false;
}

void Model::build_elastic_radii() const {
  // Drucker–Prager yield function f = sqrt(J2) + eta p - xi c (DruckerPrager::update). For a
  // strain change de from the committed state the stress changes by
  // ds = 2G dev(de) + K tr(de) I, so f changes by at most
  //   sqrt(J2(ds)) + |eta| |dp| <= (sqrt(2) G + sqrt(3) |eta| K) ||de||_F
  // (sqrt(J2) is a seminorm), and ||de||_F <= ||grad du||_F
  // <= ||dN/dx||_2 ||du_e - mean||_F. Half the smallest distance to the cone over
  // that constant is the radius (the other half covers the rounding of the check).
  build_geometry_cache();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  const auto count = static_cast<std::ptrdiff_t>(nonlinear_elements_.size());
  elastic_radius_.assign(nonlinear_elements_.size(), 0.0);
  const std::vector<RegionCone> cones = region_cones(regions_);
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    const auto e = static_cast<std::size_t>(nonlinear_elements_[static_cast<std::size_t>(k)]);
    const auto region = static_cast<std::size_t>(mesh_.element_block[e]);
    const DruckerPrager* dp = cones[region].law;
    const std::int32_t slot = geometry_slot_[e];
    if (dp == nullptr || slot < 0) continue;  // radius 0: never provably elastic
    const DruckerPrager::Constants& cst = cones[region].constants;
    const double lip = std::sqrt(2.0) * cst.shear + std::sqrt(3.0) * std::abs(cst.eta) * cst.bulk;
    double r = std::numeric_limits<double>::infinity();
    for (std::size_t q = 0; q < ng && r > 0.0; ++q) {
      const YieldValue y = yield_value(committed_[e * ng + q].stress, *dp, cst);
      const double g = gradient_norm_[static_cast<std::size_t>(slot) * ng + q];
      r = y.f < -1e-9 * y.scale && g > 0.0 ? std::min(r, -y.f / (lip * g)) : 0.0;
    }
    elastic_radius_[static_cast<std::size_t>(k)] = std::isfinite(r) ? 0.5 * r : 0.0;
  }
  radii_ready_ = true;
}

bool Model::nonlinear_stays_elastic(const Eigen::VectorXd& u) {
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::nonlinear_stays_elastic: u must have dof_count() entries");
  build_linear_split();
  if (trial_evaluated_ || committed_nl_u_.size() != u.size()) return false;
  if (!radii_ready_) build_elastic_radii();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  const double* uu = u.data();
  const double* uc = committed_nl_u_.data();
  const auto count = static_cast<std::ptrdiff_t>(nonlinear_elements_.size());
  const std::vector<RegionCone> cones = region_cones(regions_);
  bool ok = true;
#pragma omp parallel for schedule(static) reduction(&& : ok) if (count >= kMinParallelElements)
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    if (!ok) continue;
    const auto e = static_cast<std::size_t>(nonlinear_elements_[static_cast<std::size_t>(k)]);
    const auto& conn = mesh_.elements[e];
    // 1. The bound: the change of the nodal displacements less their mean
    //    (a translation strains nothing) inside the element's radius.
    Vec60 ue, d;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int a = 0; a < 20; ++a) {
      const auto i = static_cast<std::size_t>(3 * conn[static_cast<std::size_t>(a)]);
      for (int c = 0; c < 3; ++c) {
        const auto ic = i + static_cast<std::size_t>(c);
        ue[3 * a + c] = uu[ic];
        d[3 * a + c] = uu[ic] - uc[ic];
        mean[c] += d[3 * a + c];
      }
    }
    mean /= 20.0;
    double s2 = 0.0;
    for (int a = 0; a < 20; ++a) s2 += (d.segment<3>(3 * a) - mean).squaredNorm();
    // (The rounding of the mean's removal: a relative 1e-12 of the translation.)
    if (std::sqrt(s2) + 1e-12 * mean.norm() < elastic_radius_[static_cast<std::size_t>(k)])
      continue;
    // 2. Else the trial stress of each point from its committed state (as
    //    DruckerPrager::update forms it), strictly inside the cone.
    const auto region = static_cast<std::size_t>(mesh_.element_block[e]);
    const DruckerPrager* dp = cones[region].law;
    const std::int32_t slot = geometry_slot_[e];
    if (dp == nullptr || slot < 0) {
      ok = false;
      continue;
    }
    const DruckerPrager::Constants& cst = cones[region].constants;
    const double* jinv = inv_jacobian_.data() + static_cast<std::size_t>(slot) * ng * 9;
    const MaterialPoint* c = committed_.data() + e * ng;
    ok = ng == 27 ? trial_inside_cone(table27(), ue, jinv, c, *dp, cst)
                  : trial_inside_cone(table8(), ue, jinv, c, *dp, cst);
  }
  return ok;
}

void Model::defer_nonlinear_points(const Eigen::VectorXd& u) {
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::defer_nonlinear_points: u must have dof_count() entries");
  if (trial_evaluated_ || committed_nl_u_.size() != u.size())
    throw std::logic_error(
        "Model::defer_nonlinear_points: a trial state is pending or the committed states' "
        "displacement is unknown (commit or revert an evaluation first)");
  nl_deferred_ = true;
  nl_deferred_u_ = u;
  view_ready_ = false;
}

void Model::reset_strains_keep_stress() {
  materialize_linear_points();
  settle_nonlinear_points();
  forget_nonlinear_anchor();
  for (auto* v : {&committed_, &trial_})
    for (auto& p : *v) {
      p.strain.setZero();
      p.plastic_strain.setZero();
      p.eq_plastic_strain = 0.0;
      p.mode = YieldMode::Elastic;
    }
}

void Model::set_initial_stress(const Voigt& stress, int block) {
  materialize_linear_points();
  settle_nonlinear_points();
  forget_nonlinear_anchor();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    if (block >= 0 && mesh_.element_block[e] != block) continue;
    for (std::size_t q = 0; q < ng; ++q) {
      MaterialPoint& p = committed_[e * ng + q];
      p = MaterialPoint{};
      p.stress = stress;
      trial_[e * ng + q] = p;
    }
  }
}

}  // namespace trackbed::continuum
