#pragma once
/// \file
/// 20-node serendipity hexahedron (hex20): shape functions, their natural
/// derivatives and Gauss rules (DESIGN.md §4). Node order is that of mesh.hpp
/// (= Abaqus/CalculiX C3D20 = VTK cell type 25): corners 0..7, then the
/// mid-edge nodes 8..19. Header-only plain functions, so that CPU code and a
/// future GPU backend share them.

#include <array>
#include <cstddef>

namespace trackbed::continuum::hex20 {

/// Number of nodes of a hex20.
inline constexpr int kNodes = 20;

/// Natural coordinates (xi_i, eta_i, zeta_i) of the 20 nodes (mesh.hpp order).
inline constexpr std::array<std::array<double, 3>, 20> kNodeCoords{{
    {-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},  // corners, bottom
    {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1},   // corners, top
    {0, -1, -1},  {1, 0, -1},  {0, 1, -1}, {-1, 0, -1},  // mid-edges, bottom
    {0, -1, 1},   {1, 0, 1},   {0, 1, 1},  {-1, 0, 1},   // mid-edges, top
    {-1, -1, 0},  {1, -1, 0},  {1, 1, 0},  {-1, 1, 0},   // mid-edges, vertical
}};

/// Shape functions N_i(xi, eta, zeta), DESIGN.md §4:
/// corner   N = (1+xi0)(1+eta0)(1+zeta0)(xi0+eta0+zeta0-2)/8  with xi0 = xi_i xi etc.,
/// mid-edge N = (1-xi^2)(1+eta0)(1+zeta0)/4 (xi_i = 0) and the two permutations.
/// Partition of unity and N_i(x_j) = delta_ij hold (tested).
constexpr std::array<double, 20> shape(double xi, double eta, double zeta) noexcept {
  std::array<double, 20> n{};
  for (int i = 0; i < 20; ++i) {
    const double a = kNodeCoords[i][0], b = kNodeCoords[i][1], c = kNodeCoords[i][2];
    const double x0 = a * xi, e0 = b * eta, z0 = c * zeta;
    if (i < 8) {
      n[i] = 0.125 * (1 + x0) * (1 + e0) * (1 + z0) * (x0 + e0 + z0 - 2);
    } else if (a == 0) {
      n[i] = 0.25 * (1 - xi * xi) * (1 + e0) * (1 + z0);
    } else if (b == 0) {
      n[i] = 0.25 * (1 - eta * eta) * (1 + x0) * (1 + z0);
    } else {
      n[i] = 0.25 * (1 - zeta * zeta) * (1 + x0) * (1 + e0);
    }
  }
  return n;
}

/// Natural derivatives: d[k][i] = dN_i / d(xi, eta, zeta)_k.
constexpr std::array<std::array<double, 20>, 3> shape_derivatives(double xi, double eta,
                                                                  double zeta) noexcept {
  std::array<std::array<double, 20>, 3> d{};
  for (int i = 0; i < 20; ++i) {
    const double a = kNodeCoords[i][0], b = kNodeCoords[i][1], c = kNodeCoords[i][2];
    const double x0 = a * xi, e0 = b * eta, z0 = c * zeta;
    if (i < 8) {
      // d/dxi of (1+x0)(1+e0)(1+z0)(x0+e0+z0-2)/8 = a (1+e0)(1+z0)(2 x0 + e0 + z0 - 1)/8
      d[0][i] = 0.125 * a * (1 + e0) * (1 + z0) * (2 * x0 + e0 + z0 - 1);
      d[1][i] = 0.125 * b * (1 + x0) * (1 + z0) * (x0 + 2 * e0 + z0 - 1);
      d[2][i] = 0.125 * c * (1 + x0) * (1 + e0) * (x0 + e0 + 2 * z0 - 1);
    } else if (a == 0) {
      d[0][i] = -0.5 * xi * (1 + e0) * (1 + z0);
      d[1][i] = 0.25 * b * (1 - xi * xi) * (1 + z0);
      d[2][i] = 0.25 * c * (1 - xi * xi) * (1 + e0);
    } else if (b == 0) {
      d[0][i] = 0.25 * a * (1 - eta * eta) * (1 + z0);
      d[1][i] = -0.5 * eta * (1 + x0) * (1 + z0);
      d[2][i] = 0.25 * c * (1 - eta * eta) * (1 + x0);
    } else {
      d[0][i] = 0.25 * a * (1 - zeta * zeta) * (1 + e0);
      d[1][i] = 0.25 * b * (1 - zeta * zeta) * (1 + x0);
      d[2][i] = -0.5 * zeta * (1 + x0) * (1 + e0);
    }
  }
  return d;
}

/// One Gauss point: natural coordinates and weight.
struct GaussPoint {
  double xi = 0, eta = 0, zeta = 0;  ///< natural coordinates
  double weight = 0;                 ///< quadrature weight (sum 8 over the cube)
};

/// Tensor-product Gauss–Legendre rule with n = 2 or 3 points per direction.
/// Points are ordered with xi fastest, then eta, then zeta.
template <int N>
constexpr std::array<GaussPoint, N * N * N> gauss_rule() noexcept {
  static_assert(N == 2 || N == 3, "hex20 Gauss rules: 2x2x2 or 3x3x3");
  // sqrt(1/3) and sqrt(3/5) written out: std::sqrt is not constexpr in C++20.
  constexpr double kS3 = 0.57735026918962576451;  // sqrt(1/3)
  constexpr double kS5 = 0.77459666924148337704;  // sqrt(3/5)
  std::array<double, N> x{}, w{};
  if constexpr (N == 2) {
    x = {-kS3, kS3};
    w = {1.0, 1.0};
  } else {
    x = {-kS5, 0.0, kS5};
    w = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  }
  std::array<GaussPoint, N * N * N> g{};
  std::size_t q = 0;
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) g[q++] = GaussPoint{x[i], x[j], x[k], w[i] * w[j] * w[k]};
  return g;
}

/// The 3x3x3 rule (27 points): the default, integrates the hex20 stiffness of an
/// undistorted element exactly.
inline constexpr std::array<GaussPoint, 27> kGauss3 = gauss_rule<3>();
/// The reduced 2x2x2 rule (8 points): cheaper, softer; option.
inline constexpr std::array<GaussPoint, 8> kGauss2 = gauss_rule<2>();

}  // namespace trackbed::continuum::hex20
