#pragma once
/// \file
/// The coupled DEM–FEM model (coupling/coupled_model.hpp) with the DEM in slabs over
/// MPI ranks (granular_mpi::SlabEngine) and the FE on rank 0 (issue 22; docs/notes/
/// mpi.md, "The coupling over ranks"). Every rank holds an FeSurfaceBoundary over a
/// RankSurface (rank_surface.hpp) as a boundary of its SlabEngine, so each rank
/// accumulates the nodal impulses of its own spheres' contacts with the faces only
/// (a ghost's contact is its owner's); the SubcyclingDriver runs on every rank:
///  1. the K DEM sub-steps (SlabEngine::step(K));
///  2. the hand-off: every rank's impulse-averaged nodal forces, summed onto rank 0 in
///     rank order, load the FE, which takes its step on rank 0 alone;
///  3. rank 0's new surface displacements and velocities are broadcast, and every
///     rank's interface reads them before the next DEM sub-steps.
/// The FE step stays on one rank: it is one sparse factorisation and back-substitution
/// per Newton iteration, of 130k DOFs on the section, which does not pay to distribute
/// over 2-16 ranks (docs/notes/mpi.md gives the figures).
///
/// Setup is collective and replicated as SlabEngine's: every rank constructs the model
/// with the same arguments, except the FE pieces, which are rank 0's only.

#include <mpi.h>

#include <cstdint>
#include <iosfwd>
#include <memory>

#include "trackbed/coupling/coupled_model.hpp"
#include "trackbed/coupling/fe_surface_boundary.hpp"
#include "trackbed/coupling/subcycling.hpp"
#include "trackbed/coupling_mpi/rank_surface.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace trackbed::coupling_mpi {

/// The coupled model over MPI ranks (see the file comment).
class SlabCoupledModel {
 public:
  /// Couples `engine` (on every rank; before its first step) with the FE code `fe`,
  /// whose coupled face set is `surface`: both on rank 0 only (kept by reference; they
  /// must outlive this object), ignored (may be null) on the other ranks.
  /// `elasticity` and `sampling` are taken from rank 0. From `options`: interface
  /// (its fe_load, material and initial_time derived), substeps (K >= 1, or 0: from the
  /// stiffest sphere-face contact over all ranks, as CoupledModel), dem_time_step (0:
  /// the engine's; another value must equal it), surface_material and surface_contact
  /// (as CoupledModel). Collective. Throws std::invalid_argument on every rank for
  /// substeps < 0, a surface_material out of range or with another E or nu than the
  /// FE's, or a DEM step that differs from the engine's.
  SlabCoupledModel(granular_mpi::SlabEngine& engine, coupling::TimeSteppingSubdomain* fe,
                   continuum::CoupledSurface* surface, coupling::SurfaceElasticity elasticity,
                   coupling::FeLoadSampling sampling, coupling::CoupledModelOptions options = {});
  ~SlabCoupledModel();
  SlabCoupledModel(const SlabCoupledModel&) = delete;
  SlabCoupledModel& operator=(const SlabCoupledModel&) = delete;

  /// Sets up the driver (collective; the first step calls it): resolves the engine's
  /// time step (SlabEngine::step(0)), so add the engine's last boundary before.
  void start();
  /// One coupled step (collective): K DEM sub-steps and one FE step on rank 0. The
  /// report's interface quantities (applied force, moment and DEM work, dem_work,
  /// fe_work) are the sums over the ranks, the same bits on every rank.
  const coupling::CoupledStepReport& step();
  /// Coupled steps until the time reaches `end` [s] (within half an FE step).
  void run_until(double end);

  /// Current (common) time [s]: rank 0's FE time, the same on every rank.
  [[nodiscard]] double time() const;
  /// The FE step K dt [s] (after start()).
  [[nodiscard]] double fe_time_step() const;
  /// Coupled steps so far.
  [[nodiscard]] std::int64_t step_count() const { return driver_ ? driver_->step_count() : 0; }
  /// Total work done by the spheres on the surface since the start, DEM view [J]: the
  /// ranks' drivers' running totals (each its own spheres' share,
  /// SubcyclingDriver::interface_work_dem) summed in rank order, the same bits on every
  /// rank (carried by each step's one all-gather of the report). Equals the serial
  /// CoupledModel's total to rounding (the sum of the shares is the whole).
  [[nodiscard]] double interface_work_dem() const { return work_dem_; }
  /// Total work done by the interface loads on the FE, FE view [J], summed as
  /// interface_work_dem().
  [[nodiscard]] double interface_work_fe() const { return work_fe_; }
  /// The driver of this rank (its interface work totals are this rank's share).
  [[nodiscard]] const coupling::SubcyclingDriver& driver() const;

  /// Writes the coupled run's state to `out` on rank 0 (collective; calls start()
  /// first): the engine's checkpoint (SlabEngine::save, which holds every rank's
  /// interface state), then every rank's driver state (SubcyclingDriver::save) and the
  /// FE time. The FE solver saves its own, on rank 0, as with coupling::CoupledModel
  /// (e.g. continuum::Newmark::write after this, into the same stream).
  void save(std::ostream& out);
  /// Restores what save() wrote (collective; rank 0 reads `in`, exactly save()'s bytes,
  /// so the FE's state may follow) into a model set up identically, on the rank count
  /// that saved it; then rank 0's FE solver reads its own (continuum::Newmark::read).
  /// The run continues bit for bit. Throws std::runtime_error on every rank for another
  /// rank count (each rank's interface holds its own spheres' share of the hand-off:
  /// not yet redistributed) or a stream that is not such a state.
  void load(std::istream& in);
  /// This rank's interface (its share: its own spheres' contacts).
  [[nodiscard]] coupling::FeSurfaceBoundary& interface() const { return *interface_; }
  /// Index of the interface among the engine's boundaries.
  [[nodiscard]] int interface_index() const { return interface_index_; }
  /// The engine material of the surface contacts.
  [[nodiscard]] int surface_material() const { return material_; }
  /// The surface as this rank sees it.
  [[nodiscard]] RankSurface& surface() const { return *surface_; }

 private:
  class DemSide;
  class FeSide;

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, ranks_ = 1;
  granular_mpi::SlabEngine& engine_;
  coupling::CoupledModelOptions options_;
  int material_ = -1;
  std::unique_ptr<RankSurface> surface_;
  std::shared_ptr<coupling::FeSurfaceBoundary> interface_;
  int interface_index_ = -1;
  std::unique_ptr<DemSide> dem_side_;
  std::unique_ptr<FeSide> fe_side_;
  std::unique_ptr<coupling::SubcyclingDriver> driver_;
  // The report of `mine` (this rank's) and the drivers' totals, summed over the ranks
  // in rank order into report_, work_dem_, work_fe_ (one all-gather).
  void sum_over_ranks(const coupling::CoupledStepReport& mine);
  // The stiffest sphere-face contact over all ranks' spheres (collective; after
  // the engine's step(0)): the serial stiffest_interface_contact's.
  [[nodiscard]] coupling::InterfaceContact stiffest_contact() const;

  coupling::CoupledStepReport report_;     // the last step's, summed over the ranks
  double work_dem_ = 0.0, work_fe_ = 0.0;  // the drivers' totals, summed over the ranks [J]
};

}  // namespace trackbed::coupling_mpi
