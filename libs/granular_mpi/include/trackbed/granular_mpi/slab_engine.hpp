#pragma once
/// \file
/// The DEM engine decomposed into slabs over MPI ranks (issue 22, first part;
/// docs/notes/mpi.md). LAMMPS "newton off" style ghost clumps: each rank runs an
/// ordinary granular::Engine holding its own clumps (centre of mass in its slab,
/// slab_partition.hpp) and whole copies of the other ranks' clumps within the
/// halo; it computes every contact of its own clumps (a contact with a ghost is
/// computed on both ranks), integrates all of them, and after every step
/// overwrites each ghost with its owner's exact state (ClumpMotion), so that at
/// the next force pass a ghost is where its owner put it, bit for bit.
///
/// Invariants: global clump ids (the order of add_clump) are kept; each local
/// engine holds its clumps in ascending global id, so its spheres are in the
/// serial engine's order and every pair is oriented as in the serial engine (its
/// shear history evolves identically on both ranks that compute it). Ownership
/// and ghost sets change at migrations only: when some owned centre has moved
/// more than half the migration skin since the last one (every rank agrees, by an all-reduce), the
/// state and the authoritative contact histories (a pair's from the owner of its
/// lower sphere's clump, a boundary contact's from the owner of the sphere's
/// clump) are gathered, and each rank rebuilds its engine. Deterministic for a
/// given rank count.
///
/// What it costs: the halo's pairs are computed twice, and ghosts are integrated
/// in vain (then overwritten); with halo h and slab width w that is about 2 h / w
/// of the pair work per rank (docs/notes/mpi.md gives the section's figures). A
/// migration gathers the whole state on every rank (O(N) memory per rank: fine
/// for 1e5-1e6 spheres, not for 1e7; neighbour-only migration is issue 22's next
/// part). Boundaries are each rank's own objects (the same description on every
/// rank), seen by the local engine through a view that drops the ghost spheres'
/// contacts (a ghost's contact is its owner's); after each force pass one
/// all-gather sums their reactions over the ranks in rank order, and every rank
/// sets the sum on its copy of each granular::Wall before the wall ends the step:
/// a free body (RigidWall::set_free, the sleeper, with its SpringDashpotLoad) is
/// integrated from the same numbers on every rank, so every rank has the same pose
/// bit for bit. The local engines' energies include the ghosts' pair contacts.
///
/// Setup is collective and replicated: every rank makes the same calls with the
/// same arguments (materials, templates, clumps, boundaries of its own).
///
/// Failing together: a rank that throws inside a collective call (its local step, a
/// boundary's hook, a migration's rebuild) does not leave the others waiting for it.
/// The ranks agree on failures before each exchange (a flag in the step's one
/// all-reduce, in the reactions' all-gather and around a migration's gathers), and
/// every rank then throws the same RankFailure with the failing rank's message. The
/// engine is unusable afterwards (failed(): its ranks' states no longer agree); its
/// collective calls throw std::logic_error on every rank.

#include <mpi.h>

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <iosfwd>
#include <optional>
#include <string>
#include <utility>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular_mpi/rank_failure.hpp"
#include "trackbed/granular_mpi/slab_partition.hpp"

namespace trackbed::granular_mpi {

namespace detail {
struct BoundaryReactions;
struct MotionWire;
struct PairWire;
struct BoundaryWire;
}  // namespace detail

/// How the domain is cut.
struct SlabSettings {
  int axis = 0;  ///< 0 = x (the section's long axis), 1 = y, 2 = z
  /// Interior cuts [m], ranks - 1 of them, increasing; empty = placed by counts of
  /// the clumps' initial centres (SlabPartition::by_counts) at the first step.
  std::vector<double> cuts;
  /// Migration skin s_m [m]: the clumps migrate when some centre has moved s_m / 2
  /// since the last migration, and the halo is 2 r_max + s_m. 0 = the engine's
  /// neighbour skin. Larger: fewer migrations (each gathers the whole state), more
  /// ghosts (duplicated pair work, about 2 h / w of a slab of width w).
  double migration_skin = 0.0;
};

/// A contact in global numbering: spheres are numbered as in a serial engine with
/// the same clumps added in the same order.
struct GlobalContact {
  std::int64_t sphere_a = -1;                       ///< global sphere (the lower one of a pair)
  std::int64_t sphere_b = -1;                       ///< global sphere, or -1 for a boundary contact
  std::int32_t boundary = -1;                       ///< boundary index, or -1 for a pair
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< contact point [m]
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< unit normal, from b to a [-]
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< force on a [N]
  double overlap = 0.0;                              ///< [m]
};

/// Sorts contacts by (sphere_a, boundary, sphere_b, point): the order gather_contacts()
/// returns them in, for comparing with a serial engine's contacts() in global numbering.
void sort_contacts(std::vector<GlobalContact>& contacts);

/// Wall time of this rank's steps by phase [s] (MPI_Wtime), since construction.
struct SlabTimings {
  double local_steps = 0.0;  ///< the local engine's steps (forces and integration, ghosts included)
  /// The all-gather of the boundaries' reactions inside the local steps (not in
  /// local_steps), waits included.
  double boundary_sums = 0.0;
  double ghost_refresh = 0.0;   ///< the point-to-point ghost refresh, waits included
  double migration_test = 0.0;  ///< the all-reduce deciding a migration, waits included
  double migrations = 0.0;      ///< gathers and engine rebuilds
};

/// The slab-decomposed DEM engine.
class SlabEngine {
 public:
  /// An engine over the ranks of `comm` (duplicated; every rank calls this).
  /// `settings` as for granular::Engine; time_step 0 and skin 0 are resolved over
  /// all clumps exactly as a serial engine resolves them.
  SlabEngine(MPI_Comm comm, granular::EngineSettings settings, SlabSettings slabs = {});
  ~SlabEngine();
  SlabEngine(const SlabEngine&) = delete;
  SlabEngine& operator=(const SlabEngine&) = delete;

  /// As granular::Engine::add_material; returns its index.
  int add_material(const granular::Material& material);
  /// As granular::Engine::add_template; returns its index.
  int add_template(const granular::ClumpTemplate& clump_template);
  /// Adds a clump (the same on every rank); returns its global id.
  int add_clump(int template_id, const granular::ClumpInit& init);
  /// Adds this rank's instance of a boundary (every rank adds the same one, in the
  /// same order); returns its index. The local engine holds a view of it that passes
  /// it only the contacts of this rank's own spheres. A granular::Wall (PlaneWall,
  /// RigidWall) then reports the sum over the ranks as its force() and moment() after
  /// each step, and a free RigidWall moves by that sum; any other boundary keeps its
  /// rank's share (its sum is boundary_force()).
  int add_boundary(std::shared_ptr<granular::Boundary> boundary);
  /// As granular::Engine::set_fixed, by global id (on every rank).
  void set_fixed(int clump, bool fixed);

  /// Advances n steps (collective). Throws RankFailure on every rank if one throws.
  void step(std::int64_t n = 1);
  /// Gathers the state and histories and rebuilds every rank's engine now
  /// (collective; step() does it when due). Throws RankFailure on every rank if one
  /// throws (e.g. its rebuild refuses a boundary).
  void migrate();
  /// Whether a rank failed in a collective call (then every rank's engine is unusable).
  [[nodiscard]] bool failed() const { return !failure_.empty(); }

  /// Simulated time [s].
  [[nodiscard]] double time() const;
  /// Time step [s] (resolved at the first step).
  [[nodiscard]] double time_step() const { return dt_; }
  /// The engine's communicator (its own duplicate of the one it was given).
  [[nodiscard]] MPI_Comm communicator() const { return comm_; }
  /// Number of materials, and material `id` (as added).
  [[nodiscard]] std::size_t material_count() const { return materials_.size(); }
  [[nodiscard]] const granular::Material& material(int id) const {
    return materials_.at(static_cast<std::size_t>(id));
  }
  /// This rank and the number of ranks.
  [[nodiscard]] int rank() const { return rank_; }
  [[nodiscard]] int ranks() const { return ranks_; }
  /// Number of clumps (all ranks).
  [[nodiscard]] std::size_t clump_count() const { return clumps_.size(); }
  /// The slabs (after the first step or migrate()).
  [[nodiscard]] const SlabPartition& partition() const;
  /// Migrations so far (the first build included).
  [[nodiscard]] std::int64_t migrations() const { return migrations_; }
  /// Clumps that changed owner at migrations so far (all ranks).
  [[nodiscard]] std::int64_t clumps_moved() const { return moved_; }
  /// The owner rank of each clump, by global id (as of the last migration).
  [[nodiscard]] std::span<const int> owners() const { return owner_; }
  /// This rank's engine: its clumps are local_clumps(), ascending.
  [[nodiscard]] const granular::Engine& local_engine() const { return *local_; }
  /// Global ids of the local engine's clumps, ascending (owned and ghosts).
  [[nodiscard]] std::span<const std::int32_t> local_clumps() const { return local_ids_; }
  /// Number of clumps this rank owns.
  [[nodiscard]] std::size_t owned_count() const { return owned_local_.size(); }
  /// Wall time of this rank's steps by phase.
  [[nodiscard]] const SlabTimings& timings() const { return timings_; }
  /// Number of ghost clumps on this rank (each refreshed every step: 22 doubles).
  [[nodiscard]] std::size_t ghost_count() const { return local_ids_.size() - owned_local_.size(); }

  /// Number of boundaries.
  [[nodiscard]] std::size_t boundary_count() const { return boundaries_.size(); }
  /// This rank's instance of boundary `boundary` (the object add_boundary took).
  [[nodiscard]] granular::Boundary& boundary(int boundary) const;
  /// Boundary `boundary`'s force of the last step [N]: the sum over the ranks of their
  /// own spheres' contact forces on it (each contact once), the same bits on every rank
  /// (added in rank order; deterministic for a given rank count). Zero before a step.
  [[nodiscard]] Eigen::Vector3d boundary_force(int boundary) const;
  /// Its moment about the global origin [N m], summed as boundary_force().
  [[nodiscard]] Eigen::Vector3d boundary_moment(int boundary) const;

  /// Writes a checkpoint of the whole decomposed state to `out` on rank 0 (collective;
  /// the other ranks' `out` is not touched): the global state in global clump order
  /// (every clump's ClumpMotion, the authoritative contact histories in global sphere
  /// numbering, the clock, the boundaries' summed reactions and rank 0's boundary
  /// states), then the decomposition (owners, centres at the last migration, the cuts)
  /// and every rank's local engine (granular::Engine::save). Any rank count can resume
  /// it (load()). Binary; exact doubles. Throws std::logic_error before the first step.
  void save(std::ostream& out) const;
  /// Resumes a checkpoint written by save() (collective; rank 0 reads `in`, the others'
  /// is not touched) into an engine set up identically (the same materials, templates,
  /// clumps and boundaries, in the same order; EngineSettings as at the save), before
  /// or after its first step; it reads exactly the checkpoint (a length leads it), so
  /// other states may follow it in the stream. On the rank count that saved it, every rank's engine
  /// and decomposition are restored as they were: the run continues bit for bit. On another rank
  /// count the clumps are cut anew (SlabSettings::cuts if given for this count, else by counts of
  /// the current centres) and each rank's engine is rebuilt from the global state, as a migration
  /// does (each boundary's state from rank 0's: right for walls, the same on every rank; not
  /// for a boundary whose state is its rank's share, e.g. an FE face set, which must resume
  /// on the same rank count): the run continues to rounding (each sphere's
  /// contact forces are added in another order); the engines' energy accumulators restart at zero
  /// then. Throws std::runtime_error on every rank, naming what differs, for a stream that is not
  /// such a checkpoint or was written by an engine set up otherwise; RankFailure if one rank's
  /// engine refuses it.
  void load(std::istream& in);

  /// Every clump's state by global id, gathered from the owners onto every rank
  /// (collective).
  [[nodiscard]] std::vector<granular::ClumpMotion> gather_motion() const;
  /// Every active contact of the last force pass, once (from the owner of sphere_a's
  /// clump), sorted by (sphere_a, boundary, sphere_b, point), on every rank (collective).
  [[nodiscard]] std::vector<GlobalContact> gather_contacts() const;

 private:
  struct ClumpRecord {
    int template_id = 0;
    granular::ClumpInit init;
    bool fixed = false;
    std::int64_t first_sphere = 0;  // global sphere index of its first sphere
  };
  void prepare();
  // `centres` (by global id) decide ownership and ghosts where given, `clock` (time [s],
  // step) the local engine's clock (else the current one).
  void build_local(const std::vector<granular::ClumpMotion>* motion,
                   std::span<const granular::PairContactHistory> pairs,
                   std::span<const granular::BoundaryContactHistory> boundaries,
                   const std::vector<Eigen::Vector3d>* centres = nullptr,
                   const std::pair<double, std::int64_t>* clock = nullptr);
  // load()'s halves: the whole checkpoint on every rank (broadcast from rank 0), and
  // the rebuild from it.
  void load_checkpoint(const std::string& bytes);
  void refresh_ghosts();
  // Whether some owned centre moved more than s_m / 2 since the last migration (local).
  [[nodiscard]] bool owned_moved_far() const;
  // A migration's local halves: this rank's owned states and authoritative histories
  // (the owner's: of a pair's lower sphere, of a boundary contact's sphere), and the
  // rebuild from every rank's.
  void pack_migration(std::vector<detail::MotionWire>& motion, std::vector<detail::PairWire>& pairs,
                      std::vector<detail::BoundaryWire>& boundaries) const;
  void unpack_migration(const std::vector<detail::MotionWire>& motion,
                        const std::vector<detail::PairWire>& pairs,
                        const std::vector<detail::BoundaryWire>& boundaries,
                        const std::pair<double, std::int64_t>* clock = nullptr);
  // This rank's owned clumps' states (local).
  [[nodiscard]] std::vector<detail::MotionWire> owned_motion() const;
  // Throws std::logic_error naming `caller` once a rank failed.
  void check_usable(const char* caller) const;
  // Collective: returns if no rank passed an error; otherwise every rank throws the
  // RankFailure of the lowest failing rank, with its message, `phase` naming where.
  void agree(const std::optional<std::string>& error, const std::string& phase);
  // Every rank: takes `origin`'s message (broadcast from it) and throws RankFailure.
  [[noreturn]] void fail_together(int origin, const std::optional<std::string>& error,
                                  const std::string& phase);

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, ranks_ = 1;
  granular::EngineSettings settings_;
  SlabSettings slab_settings_;
  std::vector<granular::Material> materials_;
  std::vector<granular::ClumpTemplate> templates_;
  std::vector<std::shared_ptr<granular::Boundary>> boundaries_;  // the ranks' views (RankBoundary)
  std::unique_ptr<detail::BoundaryReactions> reactions_;         // their sums over the ranks
  std::vector<ClumpRecord> clumps_;
  std::int64_t sphere_total_ = 0;
  bool prepared_ = false;
  double dt_ = 0.0, skin_ = 0.0;
  double migration_skin_ = 0.0;  // resolved SlabSettings::migration_skin [m]
  std::unique_ptr<SlabPartition> partition_;
  std::unique_ptr<granular::Engine> local_;
  std::vector<int> owner_;                         // by global id
  std::vector<std::int32_t> local_ids_;            // local clump -> global id
  std::vector<std::int32_t> owned_local_;          // local indices of owned clumps
  std::vector<std::int64_t> local_sphere_global_;  // local sphere -> global sphere
  std::vector<Eigen::Vector3d> anchor_;  // per owned (owned_local_ order): centre at migration
  // Ghost refresh: per peer rank, local indices sent (own clumps ghosted there) and
  // received (its clumps ghosted here), both in ascending global id.
  std::vector<std::vector<std::int32_t>> send_, recv_;
  std::vector<std::vector<double>> send_buf_, recv_buf_;
  std::int64_t migrations_ = 0, moved_ = 0;
  std::string failure_;  // the RankFailure's message once a rank failed; empty before
  SlabTimings timings_;
};

}  // namespace trackbed::granular_mpi
