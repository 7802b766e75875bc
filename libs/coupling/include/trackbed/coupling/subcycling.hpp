#pragma once
/// \file
/// Subcycled DEM–FEM time stepping (DESIGN.md §5): one FE step per K DEM steps
/// (K by default from the interface's contact time, substep_limit.hpp), through an abstract
/// time-stepping subdomain interface so that any DEM or FE code can sit on either side.
///
/// One coupled step from t_n to t_{n+1} = t_n + K dt, with the default
/// FaceMotion::Held of the interface (or Predicted):
///  1. the DEM side advances K steps of dt through [t_n, t_{n+1}], seeing the
///     faces at the FE state of t_n (or predicted forward from it), the
///     interface accumulating the nodal impulses N_i F dt;
///  2. their impulse average is handed to the FE surface
///     (FeSurfaceBoundary::hand_off_nodal_forces) and the FE side advances one
///     step to t_{n+1} under it;
///  3. the interface reads the new FE state.
/// FaceMotion::Extrapolated runs in the same order as Held.
/// With FaceMotion::Interpolated the FE step comes first (under the previous
/// window's average) and the DEM window sees the faces move linearly between
/// the FE states at t_n and t_{n+1}: one FE step of load lag.
/// The diagnostics report the interface work seen by both sides
/// (interface_work_dem vs interface_work_fe); their difference is the energy
/// the subcycling creates or destroys.

#include <Eigen/Core>
#include <iosfwd>

#include <cstdint>
#include <string>
#include <vector>

#include "trackbed/coupling/fe_surface_boundary.hpp"
#include "trackbed/coupling/substep_limit.hpp"

namespace trackbed::coupling {

/// A subdomain that advances in time by steps (the DEM or the FE side).
class TimeSteppingSubdomain {
 public:
  virtual ~TimeSteppingSubdomain();
  /// Name for logs.
  [[nodiscard]] virtual std::string name() const = 0;
  /// Current time of the subdomain [s].
  [[nodiscard]] virtual double time() const = 0;
  /// Advances one step of dt [s] (> 0).
  virtual void advance(double dt) = 0;
  /// Advances n steps of dt [s] (n >= 1): the same as n calls of advance(dt)
  /// (the default does that), which a subdomain may run faster together (the
  /// DEM engine shares one clump pass between consecutive steps).
  virtual void advance_steps(int n, double dt);
  /// Mechanical energy held by the subdomain now [J]: kinetic + stored elastic
  /// + gravitational potential (dissipated energy excluded), for the coupled
  /// energy balance; NaN (the default) if the subdomain does not book it.
  [[nodiscard]] virtual double mechanical_energy() const;
};

/// Settings of the subcycling.
struct SubcyclingOptions {
  /// K: DEM steps per FE step (>= 1); 0 (the default) = from the interface's
  /// contact time: the largest K that substep_limit() allows for `contact`,
  /// the interface's FaceMotion and `energy_tolerance` (needs `contact`).
  int substeps = 0;
  double dem_time_step = 0.0;  ///< dt of the DEM side [s] (> 0); the FE step is K dt
  /// The stiffest sphere–face contact of the interface (e.g. from
  /// stiffest_interface_contact()). Unset (sphere_radius = 0): no automatic K
  /// and no check of a given one.
  InterfaceContact contact;
  /// Largest relative energy error of an impact through the interface that
  /// the automatic K allows and above which a given K is warned about [-].
  double energy_tolerance = 0.02;
  /// Whether the constructor logs its choice of K and its warnings (spdlog).
  /// A driver on every rank of a decomposed model logs on one (the others
  /// compute the same K from the same reduced contact and set false).
  bool log = true;
};

/// Diagnostics of one coupled step.
struct CoupledStepReport {
  double time = 0.0;          ///< time at the end of the step [s]
  InterfaceTransfer applied;  ///< the averaged load the FE step carried
  /// Work of that load on the FE surface during the FE step, sum F_i . du_i [J].
  double fe_work = 0.0;
  /// Work done by the spheres on the surface during this step's DEM sub-steps [J].
  double dem_work = 0.0;
};

/// The subcycling driver (see the file comment for the order of operations).
class SubcyclingDriver {
 public:
  /// Couples `dem` and `fe` through `interface`, whose surface must be the FE
  /// side's coupled surface and which must be one of the DEM side's
  /// boundaries. All three are kept by reference. With substeps = 0, K is
  /// substep_limit(contact, dem_time_step, interface.motion(),
  /// energy_tolerance).max_substeps; a given K above that limit, or a contact
  /// that even K = 1 does not resolve, is warned about (spdlog::warn, once per
  /// driver, unless options.log is false). Throws std::invalid_argument for substeps < 0, substeps
  /// = 0 without a contact, dem_time_step <= 0, or subdomain/interface times that do not agree.
  SubcyclingDriver(TimeSteppingSubdomain& dem, TimeSteppingSubdomain& fe,
                   FeSurfaceBoundary& interface, SubcyclingOptions options);

  /// One FE step and its K DEM sub-steps; returns its diagnostics (kept
  /// until the next step: last_step()).
  const CoupledStepReport& step();
  /// Coupled steps until the time reaches `end` [s] (within rounding).
  void run_until(double end);

  /// Current (common) time [s].
  [[nodiscard]] double time() const { return fe_.time(); }
  /// The FE step K dt [s].
  [[nodiscard]] double fe_time_step() const { return options_.substeps * options_.dem_time_step; }
  /// The options, substeps resolved (>= 1).
  [[nodiscard]] const SubcyclingOptions& options() const { return options_; }
  /// The limit substep_limit() gave for options().contact (default-constructed
  /// where the contact is unset).
  [[nodiscard]] const SubstepLimit& substep_limit() const { return limit_; }
  /// Diagnostics of the latest coupled step (all zero before the first).
  /// Only the latest is kept: a driver's memory does not grow with the run.
  [[nodiscard]] const CoupledStepReport& last_step() const { return last_; }
  /// Coupled (FE) steps taken so far, those before a restart included [-].
  [[nodiscard]] std::int64_t step_count() const { return steps_; }
  /// Total work done by the spheres on the surface, DEM view [J].
  [[nodiscard]] double interface_work_dem() const { return work_dem_; }
  /// Total work done by the interface loads on the FE side, FE view [J].
  [[nodiscard]] double interface_work_fe() const { return work_fe_; }
  /// Writes the driver's own state (the interface work totals, the step
  /// count and the latest step's diagnostics). The subdomains and the interface save their own
  /// state (granular::Engine::save includes the FeSurfaceBoundary's, the FE solver writes its own);
  /// together they continue a coupled run bit-identically.
  void save(std::ostream& out) const;
  /// Restores what save() wrote; throws std::runtime_error for a bad or
  /// truncated stream.
  void load(std::istream& in);

 private:
  TimeSteppingSubdomain& dem_;
  TimeSteppingSubdomain& fe_;
  FeSurfaceBoundary& interface_;
  SubcyclingOptions options_;
  SubstepLimit limit_;
  CoupledStepReport last_;
  std::int64_t steps_ = 0;
  std::vector<Eigen::Vector3d> u_before_, u_after_;
  double work_dem_ = 0.0, work_fe_ = 0.0;
};

}  // namespace trackbed::coupling
