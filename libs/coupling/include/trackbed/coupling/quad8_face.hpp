#pragma once
/// \file
/// Geometry of one deformed 8-node face of a hex20 (DESIGN.md §5): the forward
/// map x(s, t) = sum N8_i(s, t) x_i, its inverse mapping (eqs 19–22) and the
/// closest point of a sphere centre on the curved face, and the equivalent
/// nodal forces of a point force by virtual work (eqs 12–18).
///
/// Node order is the 8-node-quad order of continuum/quad8.hpp: corners
/// (-1,-1), (+1,-1), (+1,+1), (-1,+1), then the mid-sides of edges 0-1, 1-2,
/// 2-3, 3-0. On the top face of a hex20 (zeta = +1) (s, t) = (xi, eta) and
/// N8_i(s, t) = N20_i(xi, eta, 1) for the face's nodes; the other twelve
/// hex20 functions vanish there.
///
/// Everything here is allocation-free and non-virtual: it runs per contact.

#include <Eigen/Core>
#include <optional>

#include <array>

namespace trackbed::coupling {

/// Current (deformed) coordinates of the 8 nodes of one face [m], quad8 order.
using Quad8Nodes = std::array<Eigen::Vector3d, 8>;

/// Position x(s, t) = sum N8_i(s, t) x_i on the face [m] (DESIGN.md §5).
[[nodiscard]] Eigen::Vector3d quad8_point(const Quad8Nodes& x, double s, double t) noexcept;

/// Unit normal (dx/ds x dx/dt)/|...| at (s, t): the outward normal for faces
/// ordered counter-clockwise seen from outside (continuum::SurfaceFace).
/// Returns the zero vector where the map is singular (degenerate face).
[[nodiscard]] Eigen::Vector3d quad8_normal(const Quad8Nodes& x, double s, double t) noexcept;

/// Tuning and tolerances of the Newton iterations below.
struct Quad8NewtonOptions {
  /// Convergence when the Newton step in (s, t) is below this (natural
  /// coordinates are O(1), so this is a relative test) [-].
  double step_tolerance = 1e-13;
  /// A point counts as inside the face when |s|, |t| <= 1 + inside_tolerance [-].
  double inside_tolerance = 1e-10;
  /// Iteration limit; exceeding it throws (the face is folded or degenerate).
  int max_iterations = 50;
  /// quad8_closest_point only: when the point projects outside the face, return
  /// at once with inside == false and (s, t) the outside stationary point,
  /// without the edge search (point and normal are then not set). A caller that
  /// needs edge contacts only when no face holds the point inside saves the
  /// edge search for all the others.
  bool interior_only = false;
  /// quad8_closest_point only: when Newton does not converge inside the face
  /// (a folded or strongly dimpled face), return the nearest point found with
  /// converged == false instead of throwing.
  bool throw_on_failure = true;
  /// quad8_closest_point only: also stop when Newton's quadratic error
  /// estimate of the next step (from the exact second derivatives of the
  /// closest-point conditions at the iterate, safety factor 4) is below
  /// step_tolerance after a full Newton step below 1e-4: one frame fewer per
  /// converged solve (a warm start near the solution then takes one step).
  /// false: stop only on a step below step_tolerance (the plain test).
  bool quadratic_estimate = true;
};

/// Result of the in-plane inverse mapping, eqs (19)–(22).
struct Quad8InverseXY {
  double s = 0.0;       ///< natural coordinate s (= xi on a hex20 top face) [-]
  double t = 0.0;       ///< natural coordinate t (= eta) [-]
  bool inside = false;  ///< |s|, |t| <= 1 + tolerance: the point's vertical line meets this face
  int iterations = 0;   ///< Newton iterations used
};

/// Inverse mapping of DESIGN.md eqs (19)–(22): solves
///   f(s, t) = px - sum N8_i x_i = 0,   g(s, t) = py - sum N8_i y_i = 0
/// by Newton's method with the 2x2 in-plane Jacobian, starting from the affine
/// map at the face centre (exact for parallelogram faces). This is the mapping
/// of the study: a vertical projection, right for a point *on* a face whose
/// normal is not horizontal (observation points, a point already on the
/// surface). The unconstrained solution is returned, so points outside the
/// face give |s| or |t| > 1 and inside == false.
/// \throws std::runtime_error if the face is vertical/degenerate in plan view
///         (singular Jacobian) or Newton does not converge; the message says which.
[[nodiscard]] Quad8InverseXY quad8_inverse_xy(const Quad8Nodes& x, double px, double py,
                                              const Quad8NewtonOptions& options = {});

/// Closest point of a 3-D point (a sphere centre) on the face.
struct Quad8ClosestPoint {
  double s = 0.0;  ///< natural coordinate of the closest point, in [-1, 1] [-]
  double t = 0.0;  ///< natural coordinate of the closest point, in [-1, 1] [-]
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< x(s, t) [m]
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< unit outward face normal at (s, t) [-]
  /// True when the unconstrained minimiser of the distance lies in the face
  /// (the point projects orthogonally into the face); false when the closest
  /// point lies on an edge or corner, i.e. the point projects outside the face.
  bool inside = false;
  int iterations = 0;  ///< Newton iterations used
  /// False only with Quad8NewtonOptions::throw_on_failure == false, when Newton
  /// did not converge: (s, t) is then the nearest point found, not exact.
  bool converged = true;
};

/// Closest point on the curved face of a point p, by Newton's method on the
/// closest-point conditions
///   (x(s, t) - p) . dx/ds = 0,   (x(s, t) - p) . dx/dt = 0
/// with the full Hessian (first fundamental form plus the curvature terms
/// (x - p) . d2x/ds2 etc.), box-constrained to [-1, 1]^2 by an active set
/// (projected Newton) and safeguarded by backtracking on |x - p|^2 (Gauss–
/// Newton direction where the Hessian is not positive definite).
///
/// Why these conditions and not the in-plane eqs (19)–(22): a sphere touches a
/// surface at the foot of the normal through its centre. For a sphere centre a
/// radius above a tilted or curved face the vertical projection misses that
/// point by about R sin(tilt), and the normal there is not along the line to
/// the centre, so the overlap would be wrong. For a flat horizontal face both
/// give the same (s, t).
///
/// Start: the affine map at the face centre (one Gauss–Newton step from
/// (0, 0)), clamped into the face. Converged when the step is below
/// options.step_tolerance.
/// \throws std::runtime_error for a degenerate face (coincident nodes) or when
///         Newton does not converge within options.max_iterations.
[[nodiscard]] Quad8ClosestPoint quad8_closest_point(const Quad8Nodes& x, const Eigen::Vector3d& p,
                                                    const Quad8NewtonOptions& options = {});
/// The same, with Newton started at `start` = (s0, t0) instead of the affine
/// start when given (a warm start, e.g. last step's solution for the same
/// sphere and face: one or two iterations then). When Newton does not converge
/// inside the face, it restarts from the nearest of a 9 x 9 sample of the face
/// before it throws.
[[nodiscard]] Quad8ClosestPoint quad8_closest_point(const Quad8Nodes& x, const Eigen::Vector3d& p,
                                                    const Quad8NewtonOptions& options,
                                                    std::optional<Eigen::Vector2d> start);

/// Monomial form of a face's map, x(s, t) = sum_k c_k m_k(s, t) with the
/// serendipity basis m = (1, s, t, s^2, s t, t^2, s^2 t, s t^2) [m]: the same
/// surface as sum N8_i x_i, evaluated with its derivatives in a few dozen
/// multiply-adds (the narrow phase's inner loop). Keeps the nodes for the edge
/// search.
struct Quad8Polynomial {
  std::array<Eigen::Vector3d, 8> c;  ///< coefficients of the monomials m_k [m]
  Quad8Nodes nodes;                  ///< the nodes it was built from [m]
  double size = 0.0;                 ///< largest corner-to-corner diagonal [m]
  /// Bounds over the enlarged square |s|, |t| <= 1.5 that Newton's local
  /// error estimate uses [m^2]: 3 max|x_s . x_ss|, max|2 x_s . x_st + x_t . x_ss|,
  /// max|2 x_t . x_st + x_s . x_tt|, 3 max|x_t . x_tt| (from the coefficient
  /// norms; all zero for a flat parallelogram, where one Newton step is exact).
  std::array<double, 4> curvature_bounds{};
};

/// The monomial form of the face with nodes `x` (exact: the quad8 functions
/// expanded).
[[nodiscard]] Quad8Polynomial quad8_polynomial(const Quad8Nodes& x) noexcept;

/// quad8_closest_point on a face given in monomial form (the same algorithm
/// and results to round-off; cheaper when one face serves many points).
[[nodiscard]] Quad8ClosestPoint quad8_closest_point(const Quad8Polynomial& face,
                                                    const Eigen::Vector3d& p,
                                                    const Quad8NewtonOptions& options,
                                                    std::optional<Eigen::Vector2d> start);

/// Equivalent nodal forces of a point force (DESIGN.md eqs 12–18, virtual work):
/// F_i = N8_i(s, t) F_con on the 8 face nodes [N] (= N20_i(xi, eta, 1) F_con; the
/// other twelve nodes of the hex20 get nothing). Their sum is F_con for any
/// (s, t) (partition of unity). Their moment about any point equals the moment
/// of F_con applied at the mapped point x(s, t) = sum N_i x_i (because sum N_i x_i
/// is that point), so the force must be applied there, not at a point off the
/// surface.
[[nodiscard]] std::array<Eigen::Vector3d, 8> equivalent_nodal_forces(
    double s, double t, const Eigen::Vector3d& force) noexcept;

}  // namespace trackbed::coupling
