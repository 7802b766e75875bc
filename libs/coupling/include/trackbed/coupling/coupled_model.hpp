#pragma once
/// \file
/// The coupled DEM–FEM model (DESIGN.md §5): a granular engine and a continuum
/// model joined at an FE face set, with the choices the coupling needs derived
/// from the two sides instead of kept in step by hand:
///  - the load sampling of the interface (FeLoadSampling) from the Newmark
///    solver's ExtraForceSampling, so that each FE step's impulse is the DEM
///    window's;
///  - the DEM-side material of the surface: the FE surface's Young's modulus and
///    Poisson's ratio enter the sphere–face Hertz law (fe_surface_boundary.hpp),
///    so the model adds them to the engine's material table (or checks an
///    existing entry against them);
///  - the start time of the interface (the FE solver's time) and the check that
///    both sides start together;
///  - the DEM step (the engine's) and the FE/DEM step ratio K from the
///    interface's stiffest contact (substep_limit.hpp) unless given.
/// It owns the FE surface, the FeSurfaceBoundary (added to the engine as a
/// boundary), the subdomain adapters and the SubcyclingDriver; the engine and
/// the FE solver stay the caller's.
///
/// Use: build the engine (materials, templates, clumps) and the FE solver
/// (initialised), construct the CoupledModel, add any further boundaries, then
/// step() / run_until(). The driver is set up by start(), which the first step
/// calls if the caller did not: K and the DEM step are fixed then, from the
/// engine's spheres and materials at that moment.

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>

#include "trackbed/continuum/coupled_surface.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/coupling/coupled_step_observer.hpp"
#include "trackbed/coupling/fe_surface_boundary.hpp"
#include "trackbed/coupling/subcycling.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::coupling {

/// Elastic constants of the FE material at the coupled surface.
struct SurfaceElasticity {
  double youngs_modulus = 0.0;  ///< E [Pa], > 0
  double poisson_ratio = 0.0;   ///< nu [-], in (-1, 0.5)
};

/// The choices of a CoupledModel that are the caller's; everything else is derived.
struct CoupledModelOptions {
  /// Settings of the interface (name, motion, broad phase, Newton). Its
  /// fe_load, material and initial_time are derived and overwritten.
  FeSurfaceBoundaryOptions interface;
  /// K: DEM steps per FE step (>= 1); 0 (the default) = the largest that
  /// substep_limit() allows for the stiffest sphere–face contact.
  int substeps = 0;
  /// DEM step [s]; 0 (the default) = the engine's (Engine::time_step()).
  double dem_time_step = 0.0;
  /// Largest relative impact energy error the automatic K allows [-].
  double energy_tolerance = 0.02;
  /// Impact speed of the stiffest-contact estimate [m/s] (stiffest_interface_contact).
  double impact_velocity = 0.5;
  /// The engine material of the surface. -1 (the default): `surface_contact`
  /// with the FE surface's E and nu is added to the engine. >= 0: that existing
  /// engine material (e.g. shared with walls), whose E and nu must equal the
  /// FE surface's (checked: std::invalid_argument otherwise).
  int surface_material = -1;
  /// Friction, restitution and damping time of the surface for the DEM contact
  /// law (with surface_material = -1); its E and nu are replaced by the FE's.
  granular::Material surface_contact;
  /// The element block (mesh.block_names) whose material the surface's E and
  /// nu come from where the face set spans several blocks; "" (the default):
  /// the one block the faces lie in.
  std::string surface_block;
};

/// The coupled DEM–FEM model (see the file comment).
class CoupledModel {
 public:
  /// Couples `engine` and the Newmark solver `fe` (initialised) at the face set
  /// `face_set` of its model. Both are kept by reference and must outlive this
  /// object. Throws std::invalid_argument for an absent or empty face set, a
  /// face set spanning several blocks without options.surface_block (or a
  /// block not in the set), or an options.surface_material out of range or
  /// with another E or nu than the FE's.
  CoupledModel(granular::Engine& engine, continuum::Newmark& fe, const std::string& face_set,
               CoupledModelOptions options = {});
  /// Couples `engine` and any FE code: `fe` advances it, `surface` is its
  /// coupled face set, `elasticity` its material at the surface and `sampling`
  /// how its integrator takes the surface forces (all kept by reference or
  /// copied; the references must outlive this object). options.surface_block
  /// is not used. Throws as the constructor above.
  CoupledModel(granular::Engine& engine, TimeSteppingSubdomain& fe,
               continuum::CoupledSurface& surface, SurfaceElasticity elasticity,
               FeLoadSampling sampling, CoupledModelOptions options = {});
  ~CoupledModel();
  CoupledModel(const CoupledModel&) = delete;
  CoupledModel& operator=(const CoupledModel&) = delete;

  /// Fixes the DEM step (options.dem_time_step, or the engine's) on the engine
  /// and K, and sets up the driver; logs K and its reason (spdlog::info). Call
  /// it after the last boundary and clump are added; a second call does
  /// nothing. Throws what SubcyclingDriver's constructor throws (e.g. the
  /// engine's and the FE's times disagree).
  void start();
  /// One coupled step: K DEM sub-steps and one FE step (SubcyclingDriver::step).
  const CoupledStepReport& step();
  /// Coupled steps until the time reaches `end` [s] (within half an FE step).
  void run_until(double end);

  /// Sets the observer of the steps (nullptr: none); kept by reference.
  void set_observer(CoupledStepObserver* observer) { observer_ = observer; }

  /// The driver (after start(); throws std::logic_error before).
  [[nodiscard]] const SubcyclingDriver& driver() const;
  /// Current (common) time [s].
  [[nodiscard]] double time() const;
  /// The FE step K dt [s] (after start()).
  [[nodiscard]] double fe_time_step() const { return driver().fe_time_step(); }
  /// Coupled (FE) steps so far, those before a restart included (0 before start()).
  [[nodiscard]] std::int64_t step_count() const { return driver_ ? driver_->step_count() : 0; }

  /// The interface (a boundary of the engine).
  [[nodiscard]] FeSurfaceBoundary& interface() const { return *interface_; }
  /// Index of the interface among the engine's boundaries.
  [[nodiscard]] int interface_index() const { return interface_index_; }
  /// The FE surface.
  [[nodiscard]] continuum::CoupledSurface& surface() const { return *surface_; }
  /// The engine material the surface contacts use.
  [[nodiscard]] int surface_material() const { return material_; }
  /// The FE surface's E and nu, as the DEM contact law uses them.
  [[nodiscard]] const SurfaceElasticity& surface_elasticity() const { return elasticity_; }
  /// The derived load sampling of the interface.
  [[nodiscard]] FeLoadSampling load_sampling() const { return sampling_; }

  /// Wall time in the DEM sub-steps (the interface's contact search included) [s].
  [[nodiscard]] double dem_seconds() const { return dem_seconds_; }
  /// Wall time in the FE steps [s].
  [[nodiscard]] double fe_seconds() const { return fe_seconds_; }
  /// Zeroes both wall times (e.g. at the start of a loaded stage).
  void reset_wall_times() { dem_seconds_ = fe_seconds_ = 0.0; }

  /// Writes the coupling's own state (the driver's: SubcyclingDriver::save,
  /// the same bytes). The engine (its save includes the interface's state) and
  /// the FE solver save their own; together they continue a run bit-identically.
  /// Calls start() first.
  void save(std::ostream& out);
  /// Restores what save() wrote (calls start() first); throws std::runtime_error
  /// for a bad or truncated stream.
  void load(std::istream& in);

 private:
  class DemSide;
  class FeSide;
  // The derived material and the interface, once the surface and FE side are known.
  void bind(double fe_time);

  granular::Engine& engine_;
  std::unique_ptr<continuum::CoupledSurface> owned_surface_;
  continuum::CoupledSurface* surface_ = nullptr;
  std::unique_ptr<TimeSteppingSubdomain> owned_fe_;
  TimeSteppingSubdomain* fe_ = nullptr;
  CoupledModelOptions options_;
  SurfaceElasticity elasticity_;
  FeLoadSampling sampling_;
  int material_ = -1;
  std::shared_ptr<FeSurfaceBoundary> interface_;
  int interface_index_ = -1;
  std::unique_ptr<DemSide> dem_side_;
  std::unique_ptr<FeSide> fe_side_;
  std::unique_ptr<SubcyclingDriver> driver_;
  CoupledStepObserver* observer_ = nullptr;
  double dem_seconds_ = 0.0, fe_seconds_ = 0.0;
};

}  // namespace trackbed::coupling
