// Private to trackbed::granular_mpi: a rank's view of a boundary that every rank holds
// a copy of (SlabEngine::add_boundary), and the sum of the boundaries' reactions over
// the ranks (docs/notes/mpi.md, "Boundaries over ranks").
//
// A ghost's contact is its owner's: the view drops the contacts of ghost spheres from
// the boundary's narrow phase, so the boundary receives its rank's own spheres'
// contacts only (the ghosts' forces are overwritten by the ghost refresh anyway). After
// the force pass, at the first boundary's end_step, one all-gather gives every rank
// every rank's partial force and moment of every boundary; each rank sums them in rank
// order (the same numbers in the same order on every rank: the same bits) and sets the
// sum on its granular::Wall copies (Wall::set_reaction) before they end the step, so a
// free body (the sleeper) is integrated identically on every rank.
#pragma once

#include <mpi.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "trackbed/granular/walls.hpp"

namespace trackbed::granular_mpi::detail {

// Thrown out of a rank's local step when the reaction exchange reports that another
// rank failed in this step; SlabEngine::step turns it into the common RankFailure.
struct PeerFailure {};

// The ranks' account of their boundaries' reactions.
struct BoundaryReactions {
  MPI_Comm comm = MPI_COMM_NULL;
  int ranks = 1;
  std::vector<std::uint8_t> owned;             // per local sphere: 1 = of an owned clump
  std::vector<granular::Boundary*> inner;      // the caller's boundaries, in order
  std::vector<granular::Wall*> walls;          // inner as a Wall, or null
  std::vector<Eigen::Vector3d> force, moment;  // last step's sums over the ranks [N], [N m]
  std::vector<double> send, recv;              // the all-gather's buffers (kept)
  bool exchanged = false;                      // this step's exchange is done
  double seconds = 0.0;                        // wall time in the exchanges [s]

  // The collective: every rank's (failed, partial force and moment of each boundary)
  // to every rank; the sums in rank order into force / moment and onto the walls.
  // Returns false (and sets nothing) if some rank reported `failed`.
  bool exchange(bool failed);
};

// Forwards everything to the caller's boundary but drops ghost spheres' contacts, and
// reports the sums over the ranks as its force and moment.
class RankBoundary final : public granular::Boundary {
 public:
  RankBoundary(std::shared_ptr<granular::Boundary> inner, BoundaryReactions& sums,
               std::size_t index)
      : inner_(std::move(inner)), sums_(sums), index_(index) {}

  [[nodiscard]] std::string name() const override { return inner_->name(); }
  [[nodiscard]] int material() const override { return inner_->material(); }
  void begin_step(double time, double dt) override { inner_->begin_step(time, dt); }
  void find_contacts(const granular::SphereView& spheres, double range,
                     std::vector<granular::BoundaryContact>& out) override;
  [[nodiscard]] double contact_cost() const override { return inner_->contact_cost(); }
  [[nodiscard]] bool finds_contacts_by_range() const override {
    return inner_->finds_contacts_by_range();
  }
  void prepare_contacts(const granular::SphereView& spheres, double range, int parts) override {
    inner_->prepare_contacts(spheres, range, parts);
  }
  void find_contacts_in(const granular::SphereView& spheres, double range, int part,
                        std::int32_t first, std::int32_t last,
                        std::vector<granular::BoundaryContact>& out) override;
  void apply_contact_forces(std::span<const granular::BoundaryContact> contacts,
                            std::span<const Eigen::Vector3d> force) override {
    inner_->apply_contact_forces(contacts, force);
  }
  void apply_contact_forces_in(int part, std::span<const granular::BoundaryContact> contacts,
                               std::span<const Eigen::Vector3d> force) override {
    inner_->apply_contact_forces_in(part, contacts, force);
  }
  void finish_contact_forces() override { inner_->finish_contact_forces(); }
  // The first boundary's end_step runs the exchange for all (every boundary's
  // reaction is complete after the force pass); then the caller's end_step.
  void end_step(double time, double dt) override;
  [[nodiscard]] Eigen::Vector3d force() const override { return sums_.force[index_]; }
  [[nodiscard]] Eigen::Vector3d moment() const override { return sums_.moment[index_]; }
  void save_state(std::ostream& out) const override { inner_->save_state(out); }
  void load_state(std::istream& in) override { inner_->load_state(in); }
  void renumber_spheres(std::span<const std::int32_t> old_index) override {
    inner_->renumber_spheres(old_index);
  }

 private:
  void drop_ghosts(std::vector<granular::BoundaryContact>& out, std::size_t first) const;

  std::shared_ptr<granular::Boundary> inner_;
  BoundaryReactions& sums_;
  std::size_t index_;
};

}  // namespace trackbed::granular_mpi::detail
