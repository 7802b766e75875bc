// FeSurfaceBoundary's forces: contact forces onto the face nodes, window impulses, the hand-off.
#include "trackbed/coupling/fe_surface_boundary.hpp"

#include <fmt/format.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <stdexcept>
#include <utility>

#include "trackbed/continuum/quad8.hpp"

namespace trackbed::coupling {
namespace {

namespace q8 = trackbed::continuum::quad8;

}  // namespace

void FeSurfaceBoundary::accumulate(std::span<const Record> records,
                                   std::span<const granular::BoundaryContact> contacts,
                                   std::span<const Eigen::Vector3d> force, ForceSums& sums) const {
  if (force.size() != contacts.size() || contacts.size() > records.size()) {
    throw std::invalid_argument(fmt::format(
        "FeSurfaceBoundary::apply_contact_forces: got {} contacts and {} forces, but the last "
        "find_contacts returned {} contacts; pass those (or a subset of them), one force each",
        contacts.size(), force.size(), records.size()));
  }
  sums.nodal.assign(step_nodal_.size(), Eigen::Vector3d::Zero());
  sums.force.setZero();
  sums.moment.setZero();
  sums.work = 0.0;
  // The engine may drop contacts (no overlap) and reorder them by (sphere,
  // feature); the records are sorted by that key, so each contact is looked up.
  // The engine passes them in that order (a subset): the record after the
  // last match is tried first, the binary search only when it does not match.
  auto next = records.begin();
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    const auto key = std::make_pair(contacts[k].sphere, contacts[k].feature);
    auto it = next;
    while (it != records.end() && std::make_pair(it->sphere, it->feature) < key && it - next < 4)
      ++it;
    if (it == records.end() || it->sphere != key.first || it->feature != key.second) {
      it = std::lower_bound(records.begin(), records.end(), key,
                            [](const Record& r, const std::pair<std::int32_t, std::int64_t>& kk) {
                              return std::make_pair(r.sphere, r.feature) < kk;
                            });
    }
    if (it == records.end() || it->sphere != key.first || it->feature != key.second) {
      throw std::invalid_argument(fmt::format(
          "FeSurfaceBoundary::apply_contact_forces: contact {} (sphere {}, feature {}) was not "
          "returned by the last find_contacts; pass the contacts it returned",
          k, key.first, key.second));
    }
    next = it + 1;
    const Record& rec = *it;
    const Eigen::Vector3d& f = force[k];
    const auto n = q8::shape(rec.s, rec.t);
    const auto& nd = faces_[rec.face].nodes;
    // Eqs (12)-(18): F_i = N_i(s, t) F, summed over the call's contacts in
    // contact order.
    for (int m = 0; m < 8; ++m) sums.nodal[nd[m]] += n[m] * f;
    sums.force += f;
    sums.moment += contacts[k].point.cross(f);
    sums.work += f.dot(contacts[k].velocity) * dt_;
  }
}

void FeSurfaceBoundary::fold(const ForceSums& sums) {
  // The window's impulses take the call's sums times dt: one multiply per node
  // instead of one per contact and node.
  for (std::size_t i = 0; i < sums.nodal.size(); ++i) {
    step_nodal_[i] += sums.nodal[i];
    impulse_[i] += dt_ * sums.nodal[i];
  }
  step_force_ += sums.force;
  step_moment_ += sums.moment;
  force_impulse_ += dt_ * sums.force;
  moment_impulse_ += dt_ * sums.moment;
  window_dem_work_ += sums.work;
  total_dem_work_ += sums.work;
}

void FeSurfaceBoundary::apply_contact_forces(std::span<const granular::BoundaryContact> contacts,
                                             std::span<const Eigen::Vector3d> force) {
  accumulate(records_, contacts, force, call_sums_);
  fold(call_sums_);
}

void FeSurfaceBoundary::apply_contact_forces_in(int part,
                                                std::span<const granular::BoundaryContact> contacts,
                                                std::span<const Eigen::Vector3d> force) {
  ThreadBuffer& buffer = buffers_[static_cast<std::size_t>(part)];
  accumulate(buffer.records, contacts, force, buffer.sums);
}

void FeSurfaceBoundary::finish_contact_forces() {
  // The parts in order, each as one apply_contact_forces call.
  for (int t = 0; t < parts_; ++t) {
    const ThreadBuffer& buffer = buffers_[static_cast<std::size_t>(t)];
    fold(buffer.sums);
    stats_.narrow_phase_tests += buffer.tests;
    stats_.unconverged += buffer.unconverged;
    stats_.contacts += static_cast<std::int64_t>(buffer.records.size());
  }
}

std::vector<Eigen::Vector3d> FeSurfaceBoundary::averaged_nodal_forces() const {
  std::vector<Eigen::Vector3d> avg(impulse_.size(), Eigen::Vector3d::Zero());
  if (window_ > 0.0) {
    for (std::size_t i = 0; i < impulse_.size(); ++i) avg[i] = impulse_[i] / window_;
  }
  return avg;
}

InterfaceTransfer FeSurfaceBoundary::hand_off_nodal_forces() {
  average_ = averaged_nodal_forces();
  if (options_.fe_load == FeLoadSampling::Trapezoidal) {
    // dt (f_n + f_{n+1}) / 2 = dt F_avg: the FE step's impulse is the window's.
    for (std::size_t i = 0; i < handed_.size(); ++i) handed_[i] = 2.0 * average_[i] - handed_[i];
  } else {
    handed_ = average_;
  }
  surface_.set_nodal_forces(handed_);
  InterfaceTransfer tr;
  tr.window = window_;
  for (const auto& f : average_) tr.force += f;
  if (window_ > 0.0) tr.moment = moment_impulse_ / window_;
  tr.dem_work = window_dem_work_;
  std::fill(impulse_.begin(), impulse_.end(), Eigen::Vector3d::Zero());
  window_ = 0.0;
  force_impulse_.setZero();
  moment_impulse_.setZero();
  window_dem_work_ = 0.0;
  return tr;
}

}  // namespace trackbed::coupling
