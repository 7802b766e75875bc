#pragma once
/// \file
/// 8-node serendipity quadrilateral: the faces of a hex20 (DESIGN.md §4, §5).
/// Node order: corners (-1,-1), (+1,-1), (+1,+1), (-1,+1), then the mid-sides
/// (0,-1), (+1,0), (0,+1), (-1,0), i.e. of edges 0-1, 1-2, 2-3, 3-0.
/// On the top face of a hex20 (local face 1, zeta = +1) these functions equal
/// the hex20 shape functions N20_i(xi, eta, 1) of the face's nodes, and the
/// other twelve hex20 functions vanish there.
/// Header-only plain functions, so that CPU and a future GPU backend share them.

#include <array>

namespace trackbed::continuum::quad8 {

/// Natural coordinates (s_i, t_i) of the 8 nodes.
inline constexpr std::array<std::array<double, 2>, 8> kNodeCoords{{
    {-1.0, -1.0},
    {1.0, -1.0},
    {1.0, 1.0},
    {-1.0, 1.0},
    {0.0, -1.0},
    {1.0, 0.0},
    {0.0, 1.0},
    {-1.0, 0.0},
}};

/// Shape functions N_i(s, t), DESIGN.md §5:
/// corners  N = (1/4)(1 + s_i s)(1 + t_i t)(s_i s + t_i t - 1),
/// mid-side N = (1/2)(1 - s^2)(1 + t_i t)  (s_i = 0)  or  (1/2)(1 - t^2)(1 + s_i s)  (t_i = 0).
/// They sum to one everywhere (partition of unity).
constexpr std::array<double, 8> shape(double s, double t) noexcept {
  std::array<double, 8> n{};
  for (int i = 0; i < 4; ++i) {
    const double si = kNodeCoords[i][0], ti = kNodeCoords[i][1];
    n[i] = 0.25 * (1.0 + si * s) * (1.0 + ti * t) * (si * s + ti * t - 1.0);
  }
  for (int i = 4; i < 8; ++i) {
    const double si = kNodeCoords[i][0], ti = kNodeCoords[i][1];
    n[i] =
        (si == 0.0) ? 0.5 * (1.0 - s * s) * (1.0 + ti * t) : 0.5 * (1.0 - t * t) * (1.0 + si * s);
  }
  return n;
}

/// Derivatives dN_i/ds (row 0) and dN_i/dt (row 1) at (s, t).
constexpr std::array<std::array<double, 8>, 2> shape_derivatives(double s, double t) noexcept {
  std::array<std::array<double, 8>, 2> d{};
  for (int i = 0; i < 4; ++i) {
    const double si = kNodeCoords[i][0], ti = kNodeCoords[i][1];
    d[0][i] = 0.25 * si * (1.0 + ti * t) * (2.0 * si * s + ti * t);
    d[1][i] = 0.25 * ti * (1.0 + si * s) * (si * s + 2.0 * ti * t);
  }
  for (int i = 4; i < 8; ++i) {
    const double si = kNodeCoords[i][0], ti = kNodeCoords[i][1];
    if (si == 0.0) {
      d[0][i] = -s * (1.0 + ti * t);
      d[1][i] = 0.5 * ti * (1.0 - s * s);
    } else {
      d[0][i] = 0.5 * si * (1.0 - t * t);
      d[1][i] = -t * (1.0 + si * s);
    }
  }
  return d;
}

}  // namespace trackbed::continuum::quad8
