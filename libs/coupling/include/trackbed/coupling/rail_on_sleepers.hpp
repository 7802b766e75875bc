#pragma once
/// \file
/// The rail on its pads on DEM sleepers (issue 21, the track section): the
/// rail as Hermite beam elements of trackbed::continuum (hermite_beam.hpp,
/// UIC60 by default), a rail pad (continuum::RailPad, spring and dashpot) at
/// each sleeper, and the sleepers as free granular::RigidWall bodies of a DEM
/// engine, in contact with the ballast there. The wheels are moving point
/// loads on the rail. The rail is integrated here, the sleepers by the engine;
/// the two meet in the pads.
///
/// Model. Sleeper j (j = 0 .. n-1) lies under rail node j e (e elements per
/// span, spacing s: the rail runs from x = 0 over sleeper 0 to (n-1) s over
/// the last one; with an extension of m seats, below, node (j + m) e); the
/// rail's ends are free, as in continuum::DiscretelySupportedRail. Free, not
/// clamped: the section's ends are not a support of the rail, and clamping
/// w = theta = 0 there would carry part of a wheel load past the sleepers into
/// a rigid ground the ballast never sees (a wheel is to stay several 1/beta =
/// 0.85 m from an end, where the free end's effect has decayed as
/// e^(-beta x); over the end sleepers of a 5-sleeper section it has not: use
/// the extension). Vertical bending only; w
/// [m] downward, theta = dw/dx. Each sleeper carries one rail seat (the
/// half-track, symmetric about the track centre line), at the body point
/// SleeperLayout::seat_point: its lateral offset is where the rail sits on the
/// sleeper. The pad's lower end moves with that point: z_j = z_j,0 - p_j . e_z
/// [m] downward, from the sleeper's pose (position and rotation, so that a
/// sleeper rolling about the track axis moves its seat), and its rate
/// zdot_j = -(v + omega x (R r)) . e_z. The pad force, compression positive,
///   F_j = k (w_j - z_j) + c (wdot_j - zdot_j)   [N],
/// pushes the rail up at node j e and the sleeper down at its seat point
/// (a vertical force there, with its moment). World z is up (the engine's
/// gravity along -z).
///
/// The rail's extension (SleeperLayout::end_seats = m > 0; DESIGN.md §9, the
/// section's ends). Free ends over the end sleepers cut the rail's influence
/// line: for N = 5 the middle sleeper's share of a wheel over it is 9.5 %
/// over the infinite track's (docs/notes/rail.md, Part 3). So the rail
/// runs on past each end sleeper over m more seats at the same spacing, each a
/// continuum::RailSeat of the track's own stiffness: the pad in series with a
/// fixed support (SleeperLayout::end_support: a point mass on a spring–dashpot
/// to the ground, continuum::DiscretelySupportedRail's seat), with
/// m s >= 3/beta ~ 2.5 m so that the ends' effect has decayed to e^(-3). x = 0
/// stays at sleeper 0: the rail spans [-m s, (n - 1 + m) s], rail node i at
/// x = -m s + i s / e, sleeper j under node (j + m) e, and the wheels load it
/// anywhere there (they roll onto the section from the extension). The
/// extension's sleepers z_k (downward) are DOFs of the rail's own linear
/// system after the rail's, factorised with it, stepped by the same Newmark
/// rule: no DEM side. They carry no weight: like the DEM sleepers, seated
/// before the rail is laid, they are taken at rest under it (their weight and
/// their support's preload cancel in the linear model). m = 0 is the free-ended
/// rail above, number for number.
///
/// Staggering (one rail step per DEM step). After DEM step n-1 -> n
/// (Engine::step(n, after_each_step): call advance() there), the sleepers'
/// poses at t_n are complete; advance() then
///  1. steps the rail t_{n-1} -> t_n by Newmark's average acceleration rule
///     (DESIGN.md §4.3, beta = 1/4, gamma = 1/2; linear, so K + 2 C / dt +
///     4 M / dt^2 is factorised once per step size) with the pads' lower ends
///     at the sleepers' z_j(t_n), zdot_j(t_n), exactly;
///  2. predicts the rail at each seat for the end of the next DEM step,
///     w^p = w_n + dt wdot_n + dt^2/2 a_n and wdot^p = wdot_n + dt a_n, and
///     sets it as the anchor of the sleeper's pad (granular::SpringDashpotLoad).
/// The sleeper then evaluates its pad force at the end of DEM step n -> n+1
/// from its own drifted pose: F = k (w^p - z_{n+1}) + c (wdot^p - zdot^e),
/// zdot^e = 2 zdot_{n+1/2} - zdot_n its end-of-step rate extrapolated from the
/// half step (granular/spring_dashpot_load.hpp). So the pad's stiffness acts on
/// the sleeper inside its velocity-Verlet step (a force of the new position),
/// the rail is implicit, and the two sides' pad forces differ by
/// k (w^p - w_{n+1}) = k dt^2/4 (a_n - a_{n+1}) = O(dt^3) a step (the rail's
/// Newmark update against its Taylor prediction) and by c (zdot_{n+1} - zdot^e)
/// = O(dt^2) (the explicit dashpot). Measured on the Winkler test bed
/// (tests/coupling/rail_on_sleepers_dynamics_test.cpp): without dashpots the
/// energy balance of rail, pads, sleepers and bed closes to 8.5e-6 of the
/// wheel's work at dt = 10 us, converging at third order; with the default pads
/// the deflection history is the discretely supported rail's (Newmark on every
/// DOF) to 1.8e-5 of its peak, at second order. Stability: the sleeper's
/// explicit step needs omega dt < 2 for omega = sqrt((k_pad + k_ballast) /
/// m_sleeper), and c_pad dt / m_sleeper < 1 for the extrapolated dashpot; with
/// the default pad (120 MN/m, 50 kN s/m) on a 150 kg half-sleeper omega =
/// 894 rad/s and c / m = 333 1/s, against DEM steps of 1e-6 .. 1e-5 s
/// (omega dt <= 0.009, c dt / m <= 0.0033): the ballast's contacts limit the step
/// long before the pad. Every DEM step, not every k-th: advance() takes 1.0 us
/// for 5 sleepers (34 DOFs), 2.8 us for 13 and 9.1 us for 41 (docs/notes/rail.md),
/// against the slice's 0.6-0.7 ms DEM step, while holding the pad force over k
/// steps would make the coupling first order and its stability limit k dt omega < ~1.
///
/// Not thread-safe; one instance per rail. advance() allocates nothing and makes
/// no indirect calls besides the wheels' x(t) and P(t).

#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <functional>
#include <iosfwd>
#include <memory>
#include <vector>

#include "trackbed/continuum/hermite_beam.hpp"
#include "trackbed/continuum/rail_seat.hpp"
#include "trackbed/continuum/rail_section.hpp"
#include "trackbed/granular/walls.hpp"

namespace trackbed::coupling {

/// The rail's layout over its sleepers and the rail's time step.
/// Invariant (validate()): sleepers >= 2, sleeper_spacing > 0,
/// elements_per_span >= 1, time_step > 0, seat_point and rail_gravity finite,
/// end_seats >= 0, end_support valid where end_seats > 0.
struct SleeperLayout {
  int sleepers = 5;              ///< n, the number of sleepers (n - 1 spans)
  double sleeper_spacing = 0.6;  ///< s [m]
  int elements_per_span = 4;     ///< e, beam elements between two sleepers
  /// The rail seat on each sleeper [m], in the sleeper's body frame: its
  /// lateral offset from the sleeper's centre (the rail's position across the
  /// half-track), at the sleeper's top face.
  Eigen::Vector3d seat_point = Eigen::Vector3d::Zero();
  /// Gravity on the rail's mass [m/s^2], downward (0: a weightless rail).
  double rail_gravity = 9.81;
  /// The rail's step dt [s]: the DEM engine's step (set_time_step changes it).
  double time_step = 1e-5;
  /// m, the rail's extension (file comment): seats beyond each end sleeper at
  /// the same spacing, at x = -m s .. -s and n s .. (n - 1 + m) s. 0: the rail
  /// ends, free, over the end sleepers. The section's ends need m s >= 3/beta
  /// (2.5 m on the default track: m = ceil(2.5 m / s) = 5 at s = 0.6 m).
  int end_seats = 0;
  /// What each extension seat's pad rests on: a fixed support of the track's
  /// own stiffness, so that the seat (the rail's pad in series with it) has the
  /// track's equivalent stiffness k_eq = k_f s, k_f the support modulus per
  /// rail [N/m^2]. Computed by continuum::support_for_equivalent_stiffness(pad,
  /// k_eq): k_s = k_pad k_eq / (k_pad - k_eq). Default: continuum::SleeperSupport's
  /// 150 kg on 40 MN/m, undamped, which with the default 120 MN/m pad is the
  /// slice's k_eq = 30 MN/m at s = 0.6 m (track_modulus 50 MN/m^2, DESIGN.md
  /// §6.4); the pads' dashpots damp it. Give it a damping [N s/m] where the
  /// ballast's is known (e.g. fitted to the DEM sleepers' response), and
  /// recompute k_s for another pad, spacing or track modulus.
  continuum::SleeperSupport end_support{};

  /// Throws std::invalid_argument naming the field, its value and the range.
  void validate() const;
};

/// A wheel on the rail: where it is and what it presses.
/// Invariant: both functions set. A wheel whose x(t) lies outside the rail,
/// [-m s, (n - 1 + m) s] (m = SleeperLayout::end_seats), loads nothing at t
/// (it has not yet entered or has left the rail).
struct WheelLoad {
  std::function<double(double)> position;  ///< x(t) [m] along the rail, from sleeper 0
  std::function<double(double)> force;     ///< P(t) [N], downward
  /// A wheel at x_0 + V t with the constant force P.
  [[nodiscard]] static WheelLoad rolling(double start, double speed, double force);
};

/// The rail's energies and the work done on it [J], at time().
/// Balance (with the sleepers' side, which the engine integrates): wheel_work +
/// rail_weight_work + (work of the sleepers on the pads' lower ends) =
/// rail_kinetic + rail_strain + pad_strain + pad_dissipated + end_seat_kinetic +
/// end_seat_strain + end_seat_dissipated, to the staggering error (file comment).
struct RailEnergies {
  double rail_kinetic = 0.0;  ///< 1/2 v^T M v, the rail's consistent mass
  double rail_strain = 0.0;   ///< 1/2 u^T K_b u, the rail's bending
  double pad_strain = 0.0;    ///< sum 1/2 k (w_j - z_j)^2
  double pad_dissipated =
      0.0;  ///< sum of c (wdot_j - zdot_j)^2 dt (midpoint velocities) since the start
  double wheel_work = 0.0;        ///< wheels' work since the start (trapezoidal in the nodal loads)
  double rail_weight_work = 0.0;  ///< the rail weight's work since the start, f_g . (u - u_0)
  /// The extension's seats (0 without one): their sleepers' kinetic energy
  /// sum 1/2 m_s zdot_k^2,
  double end_seat_kinetic = 0.0;
  /// the strain in their pads and supports, sum 1/2 k_pad (w_k - z_k)^2 + 1/2 k_s z_k^2,
  double end_seat_strain = 0.0;
  /// and the dissipation in their pads' and supports' dashpots since the start,
  /// sum of (c_pad (wdot_k - zdot_k)^2 + c_s zdot_k^2) dt (midpoint velocities).
  double end_seat_dissipated = 0.0;
};

/// The rail on pads on DEM sleepers (file comment: model, staggering, limits).
class RailOnSleepers {
 public:
  /// The rail, unstressed and at rest (u = v = 0) at time `time` [s] on the
  /// sleepers as they are now (the pads unstretched), with the wheels. Adds a
  /// pad (granular::SpringDashpotLoad, vertical, at layout.seat_point) to each
  /// sleeper; the sleepers are to be free bodies of the engine that steps them
  /// (the pad acts on a free body only). Throws std::invalid_argument naming
  /// the first bad parameter, or the sleeper (0-based) whose seat point does
  /// not lie s from the previous one's horizontally (to 1e-6 s).
  RailOnSleepers(const continuum::RailSection& rail, const continuum::RailPad& pad,
                 const SleeperLayout& layout,
                 std::vector<std::shared_ptr<granular::RigidWall>> sleepers,
                 std::vector<WheelLoad> wheels, double time = 0.0);

  /// One rail step of time_step() to the sleepers' present time (file comment,
  /// staggering): to be called after each DEM step, e.g.
  /// engine.step(n, [&] { rail.advance(); }).
  void advance();
  /// Changes the step [s] (> 0; refactorises): call it with the engine's new step.
  void set_time_step(double dt);
  /// Moves the ground under the extension's supports to `settlement` [m]
  /// (downward from where it was at construction), moving at `rate` [m/s], for
  /// the next advance(): their springs and dashpots then act on z_k - g and
  /// zdot_k - gdot. The section's own sleepers settle in the ballast, while
  /// the extension's elastic seats would not: with the ground held the rail
  /// hangs the settled sleepers from their pads (the caller, e.g. the app,
  /// lets the ground follow the section's permanent settlement). Not part of
  /// save_state: the caller sets it again before the next advance(). With the
  /// ground moved, energies() reckons the supports' strain from it and leaves
  /// out the ground's work. Throws std::invalid_argument for non-finite values.
  void set_end_ground(double settlement, double rate);
  /// The extension's ground [m], downward (set_end_ground; 0 at construction).
  [[nodiscard]] double end_ground() const { return ground_; }
  /// The rail's step [s].
  [[nodiscard]] double time_step() const { return dt_; }
  /// The rail's time t_n [s].
  [[nodiscard]] double time() const { return time_; }

  /// The rail's section, pad and layout, as given (validated).
  [[nodiscard]] const continuum::RailSection& rail() const { return rail_; }
  [[nodiscard]] const continuum::RailPad& pad() const { return pad_; }
  [[nodiscard]] const SleeperLayout& layout() const { return layout_; }
  /// Number of sleepers n.
  [[nodiscard]] int sleeper_count() const { return layout_.sleepers; }
  /// Sleeper j's body.
  [[nodiscard]] const std::shared_ptr<granular::RigidWall>& sleeper(int j) const {
    return sleepers_.at(static_cast<std::size_t>(j));
  }
  /// Rail length (n - 1 + 2 m) s [m], the extension included.
  [[nodiscard]] double length() const {
    return (layout_.sleepers - 1 + 2 * layout_.end_seats) * layout_.sleeper_spacing;
  }
  /// The rail's first end x = -m s [m] (0 without an extension).
  [[nodiscard]] double rail_start() const { return -layout_.end_seats * layout_.sleeper_spacing; }
  /// Its last end x = (n - 1 + m) s [m].
  [[nodiscard]] double rail_end() const {
    return (layout_.sleepers - 1 + layout_.end_seats) * layout_.sleeper_spacing;
  }
  /// Position x [m] of sleeper j along the rail.
  [[nodiscard]] double sleeper_position(int j) const { return j * layout_.sleeper_spacing; }

  /// The rail's DOFs (w_i, theta_i) of node i (at x = rail_start() + i s / e)
  /// at 2 i, 2 i + 1 [m, rad] at time(); after them, the extension's sleepers'
  /// z_k [m] (end_seat_displacements()).
  [[nodiscard]] const Eigen::VectorXd& displacement() const { return u_; }
  /// Their rates [m/s, rad/s].
  [[nodiscard]] const Eigen::VectorXd& velocity() const { return v_; }
  /// The rail's deflection line w(x) [m] at x in [rail_start(), rail_end()]
  /// (Hermite interpolation of the nodal values), the extension included.
  /// Throws std::invalid_argument for x outside.
  [[nodiscard]] double rail_deflection(double x) const;
  /// Rail-seat forces F_j [N] at time(), compression positive (file comment):
  /// the force of the rail on sleeper j.
  [[nodiscard]] const Eigen::VectorXd& rail_seat_forces() const { return seat_force_; }
  /// The pads' lower ends z_j [m] at time(), downward from where they were at
  /// construction (the sleepers' seat points' settlement).
  [[nodiscard]] const Eigen::VectorXd& seat_displacements() const { return z_; }
  /// Their rates zdot_j [m/s] at time(), downward positive.
  [[nodiscard]] const Eigen::VectorXd& seat_velocities() const { return zdot_; }

  /// Number of the extension's seats, 2 m: k = 0 .. m - 1 before sleeper 0,
  /// k = m .. 2 m - 1 after sleeper n - 1, in the order of x.
  [[nodiscard]] int end_seat_count() const { return 2 * layout_.end_seats; }
  /// Position x [m] of extension seat k: (k - m) s before sleeper 0, (n + k - m) s after.
  [[nodiscard]] double end_seat_position(int k) const {
    const int m = layout_.end_seats;
    return (k < m ? k - m : layout_.sleepers + k - m) * layout_.sleeper_spacing;
  }
  /// The extension's rail-seat forces [N] at time(), compression positive: the
  /// pad force k_pad (w_k - z_k) + c_pad (wdot_k - zdot_k) on seat k's sleeper
  /// (size end_seat_count()).
  [[nodiscard]] const Eigen::VectorXd& end_seat_forces() const { return end_force_; }
  /// The extension's sleepers' displacements z_k [m] at time(), downward from rest.
  [[nodiscard]] Eigen::VectorXd end_seat_displacements() const { return u_.tail(end_seat_count()); }

  /// Energies and work [J] at time().
  [[nodiscard]] RailEnergies energies() const;

  /// Writes the rail's dynamic state (time, step, u, v, a, the seats' reference
  /// heights and motion, the energy sums; the extension's seats with the rail's
  /// DOFs, and m in the header) as raw bytes (core/binary_io.hpp). Without an
  /// extension the bytes are those of the free-ended rail's state.
  void save_state(std::ostream& out) const;
  /// Restores a state written by save_state into a rail built with the same
  /// layout, and sets the pads' anchors from it (the same numbers as the saved
  /// run's, so that the continuation is bit-identical once the engine's state is
  /// loaded too). Throws std::runtime_error on a truncated state or a layout
  /// mismatch (a state saved with another extension m names both).
  void load_state(std::istream& in);

 private:
  void factorise();
  void read_seats(Eigen::VectorXd& z, Eigen::VectorXd& zdot) const;
  void assemble_wheels(double t, Eigen::VectorXd& f) const;
  void update_seat_forces();
  void set_anchors();
  [[nodiscard]] int element_count() const {
    return (layout_.sleepers - 1 + 2 * layout_.end_seats) * layout_.elements_per_span;
  }
  // Sleeper j's rail node's w: node (j + m) e.
  [[nodiscard]] Eigen::Index seat_dof(int j) const {
    return 2 * static_cast<Eigen::Index>(j + layout_.end_seats) * layout_.elements_per_span;
  }
  // Extension seat k's rail node's w, and its sleeper's z_k (after the rail's DOFs).
  [[nodiscard]] Eigen::Index end_rail_dof(int k) const {
    const int m = layout_.end_seats;
    return 2 * static_cast<Eigen::Index>(k < m ? k : layout_.sleepers + k) *
           layout_.elements_per_span;
  }
  [[nodiscard]] Eigen::Index end_sleeper_dof(int k) const {
    return 2 * static_cast<Eigen::Index>(element_count() + 1) + k;
  }

  continuum::RailSection rail_;
  continuum::RailPad pad_;
  SleeperLayout layout_;
  std::vector<std::shared_ptr<granular::RigidWall>> sleepers_;
  std::vector<WheelLoad> wheels_;
  std::vector<int> pad_load_;  // index of the pad's SpringDashpotLoad on each sleeper
  continuum::HermiteBeam element_;
  Eigen::SparseMatrix<double> k_beam_, m_beam_, k_, m_, c_;
  // Natural ordering: the rail's DOF order is already banded, and without a
  // permutation the solve needs no scratch (no allocation per step).
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::NaturalOrdering<int>>
      solver_;
  Eigen::VectorXd weight_;  // consistent nodal loads of the rail's weight [N, N m]
  double dt_ = 0.0, time_ = 0.0;
  double ground_ = 0.0, ground_rate_ = 0.0;  // the extension's ground (set_end_ground)
  Eigen::VectorXd u_, v_, a_, f_wheels_;
  Eigen::VectorXd seat_height0_;  // the seat points' heights at construction [m]
  Eigen::VectorXd z_, zdot_, seat_force_;
  Eigen::VectorXd end_force_;  // the extension's rail-seat forces [N]
  RailEnergies sums_;          // the accumulated terms (dissipation and works)
  // Work vectors of advance() (sized once).
  Eigen::VectorXd f_new_, rhs_, scratch_, u_new_, a_new_, v_new_, z_new_, zdot_new_;
};

}  // namespace trackbed::coupling
