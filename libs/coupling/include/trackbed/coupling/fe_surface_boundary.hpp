#pragma once
/// \file
/// The FE face set (the embankment's top faces, or any face set) as a DEM
/// boundary (DESIGN.md §5): trackbed::granular::Boundary implemented over
/// trackbed::continuum::CoupledSurface, using only those two interfaces.
///
/// Motion. The boundary holds two FE states of the surface nodes, the previous
/// one (time t_a) and the current one (t_b); FaceMotion says how the DEM sees
/// the faces between FE steps: held at t_b (default), predicted forward, or, with
/// FaceMotion::Interpolated, at x_i(t) = X_i + u_i(t_a) + theta (u_i(t_b) -
/// u_i(t_a)), theta = (t - t_a)/(t_b - t_a), with the surface velocity the
/// derivative of that motion (= (v_a + v_b)/2 for Newmark's average-acceleration
/// rule); beyond t_b the current state is then held with the FE's own velocities.
///
/// Contact. Broad phase: a uniform grid over the face bounding boxes (a rigorous
/// bound of the curved quad8, inflated by the largest sphere radius, the
/// engine's range and a margin), rebuilt when a node moved more than the margin
/// since the last build. Narrow phase: the closest point of the sphere centre
/// on the deformed face (quad8_closest_point: Newton on the closest-point
/// conditions, which is the mapping of eqs 19–22 generalised to a sphere centre
/// off the surface); gap = signed distance - radius, normal = outward face
/// normal, surface velocity = sum N_i v_i. A sphere gets one contact per
/// flank of the surface it touches: candidates from neighbouring faces whose
/// normals are within 15 degrees of the nearest one's (a shared edge or node,
/// the dimple of a loaded node) are the same Hertz contact and are dropped.
///
/// Contact law (the engine computes it): the face is the second body of
/// infinite radius, so R* = sphere radius in eqs (5)–(6); it contributes the
/// Young's modulus and Poisson's ratio of the material `material()` points to
/// in the engine's material table, which should hold the FE material at the
/// surface (the embankment's E, v): the local Hertz indentation of the
/// embankment under a stone is far below the FE mesh resolution, so its
/// compliance belongs to the contact law, while the FE carries the global
/// deformation. The mixing rule is the engine's, e.g. 1/E* = (1-v_s^2)/E_s +
/// (1-v_f^2)/E_f.
///
/// Forces. Each contact force F on the surface at (s, t) of face e adds the
/// impulse N_i(s, t) F dt to the 8 nodes of e (eqs 12–18). hand_off_nodal_forces()
/// divides the accumulated impulse by the accumulated time and passes the
/// average to CoupledSurface::set_nodal_forces for the next FE step (impulse
/// preserving subcycling).

#include <Eigen/Core>

#include <cstdint>
#include <exception>
#include <span>
#include <string>
#include <vector>

#include "trackbed/continuum/coupled_surface.hpp"
#include "trackbed/coupling/quad8_face.hpp"
#include "trackbed/granular/boundary.hpp"

namespace trackbed::coupling {

/// How the DEM sub-steps see the faces move within an FE step.
enum class FaceMotion {
  /// DEM leads: the DEM window after the FE state at t_b sees the faces held at
  /// that state (surface velocity zero); they move to the next state when it is
  /// read. The FE step then carries the average force of exactly the window it
  /// spans (no lag). The default: robust also when the FE's undamped
  /// high-frequency modes make its nodal velocities alternate (point-like loads
  /// at nodes under Newmark's average-acceleration rule), which spoils any
  /// velocity-based prediction. The DEM-side interface work is that of the
  /// last DEM step's nodal forces over each jump. Being at rest for the DEM,
  /// held faces bias the contact damping and tangential springs of stones that
  /// ride on a moving surface (at the surface's own speed, at any K): on the
  /// track model they doubled the embankment's settlement against Extrapolated
  /// (docs/notes/app.md, session 11).
  Held,
  /// DEM leads: from the latest FE state (t_b) the faces are predicted forward,
  /// x_i(t) = X_i + u_i + tau v_i + tau^2 a_i / 2, tau = t - t_b, with a_i the
  /// finite-difference acceleration (v_i(t_b) - v_i(t_a))/(t_b - t_a) of the last
  /// two FE states (zero before there are two). Smooth surface motion for the
  /// DEM, but unstable where the FE's high modes are excited and undamped
  /// (a stone resting on a node: see the tests).
  Predicted,
  /// FE leads: the DEM window [t_a, t_b] sees the faces move linearly between
  /// two computed FE states; the FE step to t_b carried the forces of the
  /// window before it (one FE step of lag: a negative damping of about
  /// k_contact dt_FE, unstable for light, stiffly contacted nodes).
  Interpolated,
  /// DEM leads: from the latest FE state (t_b) the faces move on at the mean
  /// velocity of the last FE step, x_i(t) = X_i + u_i(t_b) + tau w_i, w_i =
  /// (u_i(t_b) - u_i(t_a)) / (t_b - t_a), tau = t - t_b (w_i = 0 before there
  /// are two states), and jump to the next state when it is read. Uses the FE
  /// displacements only: for Newmark's average-acceleration rule w_i = (v_i(t_a)
  /// + v_i(t_b)) / 2, the mean of two successive velocities, which cancels the
  /// alternation of the undamped high modes that spoils Predicted. The interface
  /// energy error of a step is (F_last - F_avg) . (jump) (F_last: the last DEM
  /// step's nodal forces, F_avg: the window's average), and the jump is the
  /// extrapolation's error O(dt_FE^2 a) instead of Held's O(dt_FE v): second
  /// order. The DEM-side interface work is sum F . w dt plus F_last . jump.
  /// Stable within its substep_limit() (a stone resting on a corner node of a
  /// soft block at K = 7 with the default DEM step: see the tests); far beyond
  /// it (K = 40 there) it feeds the ringing of the high modes, as Predicted.
  Extrapolated,
};

/// How the FE time integrator uses the nodal forces of a step, which decides
/// what hand_off_nodal_forces() passes so that the FE step's impulse equals the
/// DEM window's.
enum class FeLoadSampling {
  /// The integrator samples the load at the step ends and integrates it as a
  /// linear ramp (Newmark / trapezoidal rule with the load in the equilibrium at
  /// t_{n+1}, as continuum::Newmark does): the step's impulse is dt (f_n +
  /// f_{n+1})/2, so f_{n+1} = 2 F_avg - f_n is passed. Only the sum f_n + f_{n+1}
  /// enters the Newmark update of u and v, so the motion is exactly that under
  /// the held average F_avg; the passed values themselves alternate about it.
  Trapezoidal,
  /// The integrator holds the passed load constant over the step (e.g. with an
  /// acceleration jump M^-1 (f_new - f_old) at its start): F_avg is passed.
  HeldConstant,
};

/// Settings of an FeSurfaceBoundary.
struct FeSurfaceBoundaryOptions {
  /// Motion of the faces within an FE step (see FaceMotion).
  FaceMotion motion = FaceMotion::Held;
  /// How the FE side integrates the passed forces over its step (see FeLoadSampling).
  FeLoadSampling fe_load = FeLoadSampling::Trapezoidal;
  std::string name = "fe_surface";  ///< name in logs and results
  /// Index of the FE material at the surface in the DEM engine's material
  /// table (its E, v enter the contact law; see the file comment).
  int material = 0;
  /// Broad-phase margin [m]: face boxes are inflated by it and the grid is
  /// rebuilt once a node moved farther since the last build. 0 = automatic:
  /// 5% of the mean face diagonal.
  double margin = 0.0;
  /// Broad-phase cell edge [m]; 0 = automatic: the largest inflated face box edge.
  double cell_size = 0.0;
  /// FE time [s] of the state read at construction.
  double initial_time = 0.0;
  /// Newton tolerances of the narrow phase.
  Quad8NewtonOptions newton;
  /// With a known neighbour epoch (granular::SphereView::epoch), list for the
  /// epoch only the spheres that can come within range of a face box before it
  /// ends (the sphere within skin / 2, the faces within the broad-phase margin):
  /// an exact skip of the far ones (the same contacts as without it). false:
  /// every sphere in a grid cell holding faces is tested at every step.
  bool epoch_gap_filter = true;
};

/// What one hand-off passed to the FE side (impulse averages over the window).
struct InterfaceTransfer {
  double window = 0.0;  ///< accumulated DEM time of the window [s]
  /// Sum of the impulse-averaged nodal forces [N] (equals the averaged contact force).
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  /// Averaged moment of the contact forces about the global origin [N m]
  /// (equal to that of the nodal forces at the positions they were mapped on).
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  /// Work done by the spheres on the surface over the window, along the motion
  /// the DEM saw: sum F . v_surface dt, plus for FaceMotion::Held the last DEM
  /// step's nodal forces times the jump to the new FE state [J].
  double dem_work = 0.0;
};

/// Broad-phase statistics.
struct FeSurfaceStats {
  std::int64_t rebuilds = 0;            ///< grid builds so far
  std::int64_t narrow_phase_tests = 0;  ///< sphere-face closest-point solves in the last call
  std::int64_t contacts = 0;            ///< contacts returned by the last find_contacts
  /// Closest-point solves since construction that did not converge (folded
  /// faces); their contacts used the nearest point found. Nonzero: refine the
  /// FE mesh at the surface or reduce the load.
  std::int64_t unconverged = 0;
};

/// The FE face set as a granular::Boundary (see the file comment).
class FeSurfaceBoundary final : public granular::Boundary {
 public:
  /// Binds to `surface` (kept by reference; it must outlive this object) and
  /// reads its state at options.initial_time as both previous and current.
  /// Throws std::invalid_argument for an empty surface, node indices out of
  /// range, or negative margin / cell size.
  explicit FeSurfaceBoundary(continuum::CoupledSurface& surface,
                             FeSurfaceBoundaryOptions options = {});

  // ---- granular::Boundary ------------------------------------------------
  [[nodiscard]] std::string name() const override { return options_.name; }
  [[nodiscard]] int material() const override { return options_.material; }
  /// Moves the faces to DEM time `time` (interpolated between the FE states)
  /// and refreshes the broad phase. Throws std::invalid_argument if `time`
  /// lies before the previous FE state (Interpolated) or the current one
  /// (Predicted): the DEM may not run behind the FE.
  void begin_step(double time, double dt) override;
  /// The narrow phase of all spheres, in its own parallel region (threads of
  /// omp_get_max_threads(), from a few hundred listed spheres on).
  void find_contacts(const granular::SphereView& spheres, double range,
                     std::vector<granular::BoundaryContact>& out) override;
  /// True: inside a granular::Engine the narrow phase and the nodal forces run
  /// in the engine's force region, per thread part.
  [[nodiscard]] bool finds_contacts_by_range() const override { return true; }
  /// A contact costs a warm-started closest-point Newton (eqs (19)-(22)) and its
  /// nodal forces on top of the contact law: 4-5 sphere–sphere contacts on the
  /// reference slice (0.10-0.12 us against ~0.025 us).
  [[nodiscard]] double contact_cost() const override { return 5.0; }
  /// The serial part of the narrow phase: argument checks, the radius scan,
  /// the broad-phase grid and the listing of the spheres near faces (once per
  /// neighbour epoch). Throws std::invalid_argument for radii that do not match
  /// the positions or a negative range.
  void prepare_contacts(const granular::SphereView& spheres, double range, int parts) override;
  /// The narrow phase of the listed spheres in [first, last), as part `part`.
  void find_contacts_in(const granular::SphereView& spheres, double range, int part,
                        std::int32_t first, std::int32_t last,
                        std::vector<granular::BoundaryContact>& out) override;
  /// Accumulates the nodal impulses N_i F dt of every contact (dt of the last
  /// begin_step). The contacts may be any subset of those of the last
  /// find_contacts, in any order (they are matched by sphere and feature);
  /// throws std::invalid_argument for one that was not returned.
  void apply_contact_forces(std::span<const granular::BoundaryContact> contacts,
                            std::span<const Eigen::Vector3d> force) override;
  /// apply_contact_forces for the contacts of find_contacts_in(part): summed
  /// per part, added to the window by finish_contact_forces in part order.
  void apply_contact_forces_in(int part, std::span<const granular::BoundaryContact> contacts,
                               std::span<const Eigen::Vector3d> force) override;
  void finish_contact_forces() override;
  void end_step(double time, double dt) override;
  [[nodiscard]] Eigen::Vector3d force() const override { return step_force_; }
  [[nodiscard]] Eigen::Vector3d moment() const override { return step_moment_; }
  /// Writes the interface state that a continuation needs (both FE states of
  /// the surface nodes and their times, the running window's impulses and
  /// work, the last hand-off, the broad-phase build boxes, statistics), so
  /// that a run saved with the engine (granular::Engine::save, which calls
  /// this) and the FE solver continues bit-identically. Binary, this
  /// machine's byte order.
  void save_state(std::ostream& out) const override;
  /// Restores what save_state wrote. Throws std::runtime_error for a truncated
  /// stream, a different magic, or a surface with another node or face count.
  void load_state(std::istream& in) override;
  /// Moves each sphere's warm start (its last nearest face and (s, t)) to its
  /// new number; a new sphere (-1) starts cold.
  void renumber_spheres(std::span<const std::int32_t> old_index) override;

  // ---- the FE side ---------------------------------------------------------
  /// Reads the surface's displacements and velocities at FE time `time` [s]:
  /// the current state becomes the previous one. Throws std::invalid_argument
  /// unless time > the current FE time.
  void read_fe_state(double time);
  /// Passes the nodal forces whose FE-step impulse equals the DEM window's
  /// (the impulse average F_avg, or 2 F_avg - f_prev for FeLoadSampling::
  /// Trapezoidal) to CoupledSurface::set_nodal_forces and starts a new window.
  /// An empty window has F_avg = 0.
  InterfaceTransfer hand_off_nodal_forces();
  /// The nodal forces passed by the last hand-off [N] (zero before the first).
  [[nodiscard]] std::span<const Eigen::Vector3d> handed_off_nodal_forces() const { return handed_; }
  /// The impulse-averaged nodal forces F_avg of the last hand-off [N]: what
  /// acts on the FE surface over its step.
  [[nodiscard]] std::span<const Eigen::Vector3d> applied_nodal_forces() const { return average_; }
  /// The impulse-averaged nodal forces of the running window [N] (not yet handed off).
  [[nodiscard]] std::vector<Eigen::Vector3d> averaged_nodal_forces() const;

  // ---- state and diagnostics ----------------------------------------------
  /// Current (interpolated) positions of the surface nodes [m].
  [[nodiscard]] std::span<const Eigen::Vector3d> node_positions() const { return x_; }
  /// Current surface node velocities seen by the DEM [m/s].
  [[nodiscard]] std::span<const Eigen::Vector3d> node_velocities() const { return v_; }
  /// The face motion mode.
  [[nodiscard]] FaceMotion motion() const { return options_.motion; }
  /// The bound surface.
  [[nodiscard]] continuum::CoupledSurface& surface() const { return surface_; }
  /// FE times of the previous and current states [s].
  [[nodiscard]] double previous_fe_time() const { return t_prev_; }
  [[nodiscard]] double current_fe_time() const { return t_cur_; }
  /// Work done by the spheres on the surface since construction [J] (DEM view).
  [[nodiscard]] double total_dem_work() const { return total_dem_work_; }
  /// Broad-phase statistics.
  [[nodiscard]] const FeSurfaceStats& stats() const { return stats_; }
  /// The face (index into the surface's faces) on which the next closest-point
  /// solve for engine sphere `sphere` starts warm, or -1 (cold: no interior
  /// contact in the last narrow phase, or a sphere not seen yet).
  [[nodiscard]] int warm_face(std::size_t sphere) const {
    return sphere < warm_.size() ? warm_[sphere].face : -1;
  }
  /// Spheres the last find_contacts ran the narrow phase for (those listed for
  /// the neighbour epoch, see FeSurfaceBoundaryOptions::epoch_gap_filter).
  [[nodiscard]] std::size_t candidate_spheres() const { return near_.size(); }

 private:
  struct Record {  // per returned contact: where it sits on which face
    std::int32_t sphere;
    std::int64_t feature;
    std::int32_t face;
    double s, t;
  };
  struct ForceSums {  // of one apply call: nodal forces [N], force [N], moment [N m], work [J]
    std::vector<Eigen::Vector3d> nodal;
    Eigen::Vector3d force = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
    double work = 0.0;
  };
  // Per part of the last prepare_contacts; one cache line or more each, since
  // the parts write their counters and vectors' ends at once (no false sharing).
  struct alignas(64) ThreadBuffer {
    std::vector<granular::BoundaryContact> contacts;
    std::vector<Record> records;
    ForceSums sums;
    std::int64_t tests = 0;
    std::int64_t unconverged = 0;
    std::exception_ptr error;
  };
  // Sums of the contacts' nodal forces (eqs (12)-(18)) and resultants, each
  // contact looked up in `records`; throws for one that is not there.
  void accumulate(std::span<const Record> records,
                  std::span<const granular::BoundaryContact> contacts,
                  std::span<const Eigen::Vector3d> force, ForceSums& sums) const;
  // Adds one call's sums to the step's nodal forces and the window's impulses.
  void fold(const ForceSums& sums);
  void update_face_boxes();
  void rebuild_grid(double reach);
  // The narrow phase of sphere i against the faces [faces, faces_end) (ascending
  // face index), appending to contacts / records; counters go to `buffer`.
  void contacts_of_sphere(std::int32_t i, const std::int32_t* faces, const std::int32_t* faces_end,
                          const granular::SphereView& spheres, double range,
                          std::vector<granular::BoundaryContact>& contacts,
                          std::vector<Record>& records, ThreadBuffer& buffer);

  // The cheap screen: centre c, projected along face f's corner-plane normal,
  // lies outside its corner quad by more than the face's slack (its bulge plus
  // 5% of its size), so it cannot project into the face.
  [[nodiscard]] bool projects_outside(std::int32_t f, const Eigen::Vector3d& c) const;
  // Appends one contact of sphere i at (s, t) of `face` and its record.
  void emit_contact(std::int32_t i, std::int64_t feature, std::int32_t face, double s, double t,
                    const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double gap,
                    std::vector<granular::BoundaryContact>& contacts,
                    std::vector<Record>& records) const;

  continuum::CoupledSurface& surface_;
  FeSurfaceBoundaryOptions options_;
  std::vector<continuum::SurfaceFace> faces_;
  std::vector<Eigen::Vector3d> reference_, u_prev_, u_cur_, v_prev_, v_cur_, x_, v_;
  double t_prev_ = 0.0, t_cur_ = 0.0;
  bool held_geometry_ = false;  // FaceMotion::Held: x_ and the face boxes are of u_cur_
  bool boxes_checked_ = false;  // begin_step checked the grid against the current boxes
  double dt_ = 0.0;
  double margin_ = 0.0;

  // Face boxes of the current geometry (rigorous bounds of the curved faces).
  std::vector<Eigen::Vector3d> box_min_, box_max_;
  std::vector<Eigen::Vector3d> built_min_, built_max_;  // the boxes at the last grid build
  std::vector<Eigen::Vector3d> face_normal_;  // (x2 - x0) x (x3 - x1): corner-plane normal
  std::vector<double> face_slack_;            // in-plane screen tolerance [m]
  std::vector<Eigen::Vector3d> edge_normal_;  // 4 per face: unit in-plane inward edge normals
  std::vector<Quad8Polynomial> face_poly_;    // monomial form of each face (narrow phase)
  // Uniform grid, CSR: faces of cell c are cell_faces_[cell_start_[c] .. cell_start_[c+1]).
  Eigen::Vector3d grid_origin_ = Eigen::Vector3d::Zero();
  double cell_ = 1.0;
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  std::vector<std::int32_t> cell_start_, cell_faces_;
  double built_reach_ = -1.0;
  bool grid_valid_ = false;

  std::vector<ThreadBuffer> buffers_;
  std::vector<std::int32_t> near_;  // spheres in grid cells that hold faces
  // With the epoch gap filter: per listed sphere near_[k], the faces of its cell
  // whose grown build box lies within reach at the epoch's start (CSR,
  // near_faces_[near_face_start_[k] .. near_face_start_[k + 1]), ascending):
  // a superset of the faces it can reach in the epoch. Empty without the filter.
  std::vector<std::int32_t> near_face_start_, near_faces_;
  // near_ is kept while the engine's neighbour epoch and the grid are unchanged.
  std::int64_t near_epoch_ = 0, near_grid_version_ = -1;
  std::size_t near_count_ = 0;
  double near_r_max_ = 0.0, near_range_ = 0.0;  // r_max and range near_ was listed for
  std::vector<Record> records_;                 // of the last find_contacts, in output order
  int parts_ = 1;                               // of the last prepare_contacts
  bool listed_faces_ = false;                   // near_faces_ holds the listed spheres' faces
  // Per sphere: the face and (s, t) of its nearest interior contact of the
  // last narrow phase (face -1: none), the warm start of the next closest-point
  // solve. One record per sphere: the narrow phase reads it in one cache line.
  struct WarmStart {
    double s = 0.0, t = 0.0;
    std::int32_t face = -1;
  };
  std::vector<WarmStart> warm_;

  // Accumulators of the running window.
  std::vector<Eigen::Vector3d> impulse_;     // sum N_i F dt per node [N s]
  std::vector<Eigen::Vector3d> handed_;      // forces passed by the last hand-off [N]
  std::vector<Eigen::Vector3d> step_nodal_;  // nodal forces of the last DEM step [N]
  ForceSums call_sums_;                      // scratch of apply_contact_forces
  std::vector<Eigen::Vector3d> average_;     // F_avg of the last hand-off [N]
  double window_ = 0.0;
  Eigen::Vector3d force_impulse_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d moment_impulse_ = Eigen::Vector3d::Zero();
  double window_dem_work_ = 0.0;
  double total_dem_work_ = 0.0;
  Eigen::Vector3d step_force_ = Eigen::Vector3d::Zero(), step_moment_ = Eigen::Vector3d::Zero();
  FeSurfaceStats stats_;
};

}  // namespace trackbed::coupling
