#pragma once
// Test-only geometry of hex20 elements, independent of the library's element
// code: volume by 3x3x3 Gauss quadrature of det J (exact for the trilinear
// geometry the generators produce), and face areas by 3x3 Gauss.

#include "trackbed/continuum/mesh.hpp"

#include <Eigen/Dense>

#include <array>
#include <cmath>

namespace trackbed::continuum::test {

inline constexpr std::array<std::array<double, 3>, 20> kHex20Natural{{
    {-1, -1, -1}, {1, -1, -1}, {1, 1, -1},  {-1, 1, -1}, {-1, -1, 1}, {1, -1, 1}, {1, 1, 1},
    {-1, 1, 1},   {0, -1, -1}, {1, 0, -1},  {0, 1, -1},  {-1, 0, -1}, {0, -1, 1}, {1, 0, 1},
    {0, 1, 1},    {-1, 0, 1},  {-1, -1, 0}, {1, -1, 0},  {1, 1, 0},   {-1, 1, 0},
}};

/// Hex20 shape function values (DESIGN.md §4) at natural point p.
inline std::array<double, 20> hex20_shape(const Eigen::Vector3d& p) {
  std::array<double, 20> n{};
  for (std::size_t i = 0; i < 20; ++i) {
    const auto& c = kHex20Natural[i];
    const double a = 1 + c[0] * p[0], b = 1 + c[1] * p[1], d = 1 + c[2] * p[2];
    if (i < 8) {
      n[i] = a * b * d * (c[0] * p[0] + c[1] * p[1] + c[2] * p[2] - 2) / 8;
    } else if (c[0] == 0) {
      n[i] = (1 - p[0] * p[0]) * b * d / 4;
    } else if (c[1] == 0) {
      n[i] = a * (1 - p[1] * p[1]) * d / 4;
    } else {
      n[i] = a * b * (1 - p[2] * p[2]) / 4;
    }
  }
  return n;
}

/// Physical point of element `e` at natural point p.
inline Eigen::Vector3d hex20_point(const Mesh& m, std::size_t e, const Eigen::Vector3d& p) {
  const auto n = hex20_shape(p);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < 20; ++i)
    x += n[i] * m.nodes[static_cast<std::size_t>(m.elements[e][i])];
  return x;
}

/// Jacobian dx/dxi of element e at p by central differences of the exact
/// quadratic map (step 1e-4: truncation error of O(h^2) on a quadratic is 0).
inline Eigen::Matrix3d hex20_jacobian(const Mesh& m, std::size_t e, const Eigen::Vector3d& p) {
  Eigen::Matrix3d j;
  const double h = 0.5;  // central differences are exact for polynomials of degree <= 2 per axis
  for (int a = 0; a < 3; ++a) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[a] = h;
    j.col(a) = (hex20_point(m, e, p + d) - hex20_point(m, e, p - d)) / (2 * h);
  }
  return j;
}

inline constexpr std::array<double, 3> kGauss3Points{-0.7745966692414834, 0.0, 0.7745966692414834};
inline constexpr std::array<double, 3> kGauss3Weights{5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};

/// Volume of element e [m^3] by 3x3x3 Gauss quadrature.
inline double hex20_volume(const Mesh& m, std::size_t e) {
  double v = 0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int c = 0; c < 3; ++c)
        v += kGauss3Weights[a] * kGauss3Weights[b] * kGauss3Weights[c] *
             hex20_jacobian(m, e, {kGauss3Points[a], kGauss3Points[b], kGauss3Points[c]})
                 .determinant();
  return v;
}

/// Natural coordinates of local face f of a hex20 as a function of the face's
/// (s, t) with the outward-normal orientation of kHex20FaceNodes: evaluated by
/// interpolating the face corners' natural coordinates bilinearly.
inline Eigen::Vector3d face_natural(int f, double s, double t) {
  const auto& fn = kHex20FaceNodes[static_cast<std::size_t>(f)];
  const double w[4] = {(1 - s) * (1 - t) / 4, (1 + s) * (1 - t) / 4, (1 + s) * (1 + t) / 4,
                       (1 - s) * (1 + t) / 4};
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int c = 0; c < 4; ++c) {
    const auto& nat = kHex20Natural[static_cast<std::size_t>(fn[static_cast<std::size_t>(c)])];
    p += w[c] * Eigen::Vector3d(nat[0], nat[1], nat[2]);
  }
  return p;
}

/// Area-weighted outward normal integral (vector area) of face f of element e
/// [m^2], by 3x3 Gauss on the face.
inline Eigen::Vector3d face_vector_area(const Mesh& m, std::size_t e, int f) {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  const double h = 0.5;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const double s = kGauss3Points[i], t = kGauss3Points[j];
      const Eigen::Vector3d ds = (hex20_point(m, e, face_natural(f, s + h, t)) -
                                  hex20_point(m, e, face_natural(f, s - h, t))) /
                                 (2 * h);
      const Eigen::Vector3d dt = (hex20_point(m, e, face_natural(f, s, t + h)) -
                                  hex20_point(m, e, face_natural(f, s, t - h))) /
                                 (2 * h);
      a += kGauss3Weights[i] * kGauss3Weights[j] * ds.cross(dt);
    }
  return a;
}

}  // namespace trackbed::continuum::test
