#pragma once
/// \file
/// The Euler–Bernoulli beam element with Hermite cubic shape functions, in the
/// vertical plane: the rail's element (issue 21). Two nodes, two degrees of
/// freedom each, ordered (w_1, theta_1, w_2, theta_2): w [m] the deflection,
/// positive downward (along the wheel load), and theta = dw/dx [rad] the
/// rotation about the horizontal axis across the rail. The cubic interpolates
/// every homogeneous solution of EI w'''' = 0 exactly, so a model of such
/// elements with consistent nodal loads has exact nodal values (a point load
/// inside an element adds only the element's clamped-clamped deflection, which
/// clamped_deflection() gives).

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <vector>

namespace trackbed::continuum {

/// One Hermite cubic beam element of length L.
/// Invariant: length, bending_stiffness > 0 and mass_per_length >= 0 (the
/// caller's; DiscretelySupportedRail checks them).
struct HermiteBeam {
  double length = 0.0;             ///< L [m]
  double bending_stiffness = 0.0;  ///< EI [N m^2]
  double mass_per_length = 0.0;    ///< m [kg/m]

  /// Stiffness [N/m, N, N m] from int EI N_i'' N_j'' dx, the classical
  /// (EI / L^3) [12 6L -12 6L; 6L 4L^2 -6L 2L^2; ...].
  [[nodiscard]] Eigen::Matrix4d stiffness() const;
  /// Consistent mass [kg, kg m, kg m^2] from int m N_i N_j dx, the classical
  /// (m L / 420) [156 22L 54 -13L; ...]; no rotary inertia: it adds (r k)^2, r = sqrt(I/A)
  /// = 63 mm for UIC60, 0.6 % at the track's beta, ~10 % at the 1 kHz pinned-pinned mode.
  [[nodiscard]] Eigen::Matrix4d consistent_mass() const;
  /// Shape functions N_1..N_4 at distance x [m] from node 1 (x in [0, L]):
  /// w(x) = N(x) . (w_1, theta_1, w_2, theta_2).
  [[nodiscard]] Eigen::Vector4d shape(double x) const;
  /// dN/dx [1/m, -] at x: the rotation theta(x) = N'(x) . d, and the rate at
  /// which a moving load's nodal forces change per metre.
  [[nodiscard]] Eigen::Vector4d shape_slope(double x) const;
  /// Consistent nodal loads [N, N m] of a point force F [N] (downward) at x:
  /// F N(x), the virtual work of F on the interpolated deflection.
  [[nodiscard]] Eigen::Vector4d point_load(double force, double x) const {
    return force * shape(x);
  }
  /// Deflection [m] at x of the element clamped at both ends under a point
  /// force F at a (Roark): for x <= a, F b^2 x^2 (3 a L - (3 a + b) x) / (6 EI L^3),
  /// b = L - a, and mirrored for x > a. The exact deflection inside a loaded
  /// element is the Hermite interpolation of the nodal values plus this.
  [[nodiscard]] double clamped_deflection(double force, double a, double x) const;
};

/// Appends the consistent stiffness and mass of `elements` equal elements
/// `element` in a row to triplet lists: element e joins the nodes e and e + 1,
/// node i's DOFs are (w, theta) = (2 i, 2 i + 1).
void append_beam_row(const HermiteBeam& element, int elements,
                     std::vector<Eigen::Triplet<double>>& stiffness,
                     std::vector<Eigen::Triplet<double>>& mass);

}  // namespace trackbed::continuum
