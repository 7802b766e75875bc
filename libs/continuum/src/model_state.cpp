// Model material-point state: commit/revert, the deferred linear points, snapshots.
#include "trackbed/continuum/model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>
#include <vector>

namespace trackbed::continuum {

void Model::commit() {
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
  return committed_;
}

std::vector<MaterialPoint>& Model::material_points_mutable() {
  materialize_linear_points();
  linear_in_sync_ = false;
  nl_trial_in_sync_ = false;
  return committed_;
}

void Model::restore_material_points(const std::vector<MaterialPoint>& points) {
  if (points.size() != committed_.size())
    throw std::invalid_argument(
        fmt::format("Model::restore_material_points: {} points for a model of {} points",
                    points.size(), committed_.size()));
  materialize_linear_points();
  committed_ = points;
  trial_ = points;
  linear_in_sync_ = true;
  nl_trial_in_sync_ = true;
}

void Model::reset_strains_keep_stress() {
  materialize_linear_points();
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
