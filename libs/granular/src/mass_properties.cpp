#include "trackbed/granular/mass_properties.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

namespace trackbed::granular {

namespace {

// Ten raw moments of the solid (unit density) relative to an origin:
// V, Sx, Sy, Sz, Sxx, Syy, Szz, Sxy, Sxz, Syz.
using Moments = std::array<double, 10>;

Moments integrate(std::span<const Eigen::Vector3d> centres, std::span<const double> radii,
                  const Eigen::Vector3d& origin, const Eigen::Vector3d& lo,
                  const Eigen::Vector3d& hi, int n) {
  const double h = std::max(hi.x() - lo.x(), hi.y() - lo.y()) / n;
  const int nx = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / h - 1e-9)));
  const int ny = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / h - 1e-9)));
  // Centre the column grid on the box so that a symmetric body gives a symmetric grid.
  const double x0 = 0.5 * (lo.x() + hi.x()) - 0.5 * nx * h;
  const double y0 = 0.5 * (lo.y() + hi.y()) - 0.5 * ny * h;
  const std::size_t ns = centres.size();
  std::vector<Moments> rows(static_cast<std::size_t>(nx), Moments{});
  const double area = h * h;
  const double cell_m2 = h * h / 12.0;  // second moment of a column about its own centre line
#pragma omp parallel
  {
    std::vector<std::pair<double, double>> seg(ns);  // per thread: no allocation in the loop
#pragma omp for schedule(static)
    for (int ix = 0; ix < nx; ++ix) {
      Moments acc{};
      const double x = x0 + (ix + 0.5) * h;
      for (int iy = 0; iy < ny; ++iy) {
        const double y = y0 + (iy + 0.5) * h;
        std::size_t m = 0;
        for (std::size_t s = 0; s < ns; ++s) {
          const double dx = x - centres[s].x(), dy = y - centres[s].y();
          const double q = radii[s] * radii[s] - dx * dx - dy * dy;
          if (q > 0.0) {
            const double hz = std::sqrt(q);
            seg[m++] = {centres[s].z() - hz - origin.z(), centres[s].z() + hz - origin.z()};
          }
        }
        if (m == 0) continue;
        std::sort(seg.begin(), seg.begin() + static_cast<std::ptrdiff_t>(m));
        double l = 0.0, z1 = 0.0, z2 = 0.0;
        double a = seg[0].first, b = seg[0].second;
        auto close = [&](double s0, double s1) {
          l += s1 - s0;
          z1 += 0.5 * (s1 * s1 - s0 * s0);
          z2 += (s1 * s1 * s1 - s0 * s0 * s0) / 3.0;
        };
        for (std::size_t k = 1; k < m; ++k) {
          if (seg[k].first > b) {
            close(a, b);
            a = seg[k].first;
            b = seg[k].second;
          } else {
            b = std::max(b, seg[k].second);
          }
        }
        close(a, b);
        const double xr = x - origin.x(), yr = y - origin.y();
        acc[0] += area * l;
        acc[1] += area * xr * l;
        acc[2] += area * yr * l;
        acc[3] += area * z1;
        acc[4] += area * (xr * xr + cell_m2) * l;
        acc[5] += area * (yr * yr + cell_m2) * l;
        acc[6] += area * z2;
        acc[7] += area * xr * yr * l;
        acc[8] += area * xr * z1;
        acc[9] += area * yr * z1;
      }
      rows[static_cast<std::size_t>(ix)] = acc;
    }
  }
  Moments total{};
  for (const auto& r : rows)
    for (std::size_t k = 0; k < total.size(); ++k) total[k] += r[k];
  return total;
}

// Volume, COM and inertia about the COM (unit density) from raw moments.
void finish(const Moments& s, const Eigen::Vector3d& origin, double& volume, Eigen::Vector3d& com,
            Eigen::Matrix3d& inertia) {
  volume = s[0];
  const Eigen::Vector3d c(s[1] / s[0], s[2] / s[0], s[3] / s[0]);
  Eigen::Matrix3d second;
  second << s[4], s[7], s[8], s[7], s[5], s[9], s[8], s[9], s[6];
  second -= volume * c * c.transpose();  // parallel-axis shift to the COM
  inertia = second.trace() * Eigen::Matrix3d::Identity() - second;
  com = origin + c;
}

}  // namespace

void principal_frame(const Eigen::Matrix3d& inertia, Eigen::Vector3d& moments,
                     Eigen::Matrix3d& axes) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(inertia);
  moments = eig.eigenvalues();  // ascending
  axes = eig.eigenvectors();
  for (int k = 0; k < 2; ++k) {
    Eigen::Index imax = 0;
    axes.col(k).cwiseAbs().maxCoeff(&imax);
    if (axes(imax, k) < 0.0) axes.col(k) = -axes.col(k);
  }
  axes.col(2) = axes.col(0).cross(axes.col(1));
}

MassProperties sphere_union_mass_properties(std::span<const Eigen::Vector3d> centres,
                                            std::span<const double> radii, double density,
                                            int resolution) {
  if (centres.empty()) {
    throw std::invalid_argument("sphere_union_mass_properties: no spheres given");
  }
  if (centres.size() != radii.size()) {
    throw std::invalid_argument(
        fmt::format("sphere_union_mass_properties: {} centres but {} radii; give one radius per "
                    "sphere",
                    centres.size(), radii.size()));
  }
  if (!(density > 0.0) || !std::isfinite(density)) {
    throw std::invalid_argument(fmt::format(
        "sphere_union_mass_properties: density must be positive, got {} kg/m^3", density));
  }
  if (resolution < 8) {
    throw std::invalid_argument(fmt::format(
        "sphere_union_mass_properties: resolution {} is too coarse; use >= 8 (default {})",
        resolution, kDefaultMassResolution));
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    if (!(radii[i] > 0.0) || !std::isfinite(radii[i]) || !centres[i].allFinite()) {
      throw std::invalid_argument(fmt::format(
          "sphere_union_mass_properties: sphere {} has radius {} m or a non-finite centre; radii "
          "must be positive",
          i, radii[i]));
    }
    lo = lo.cwiseMin(centres[i] - Eigen::Vector3d::Constant(radii[i]));
    hi = hi.cwiseMax(centres[i] + Eigen::Vector3d::Constant(radii[i]));
  }
  const Eigen::Vector3d origin = 0.5 * (lo + hi);  // moments about the box centre: no cancellation

  MassProperties mp;
  mp.resolution = resolution;
  Eigen::Vector3d com;
  Eigen::Matrix3d inertia;
  finish(integrate(centres, radii, origin, lo, hi, resolution), origin, mp.volume, com, inertia);
  double v_half = 0.0;
  Eigen::Vector3d com_half;
  Eigen::Matrix3d inertia_half;
  finish(integrate(centres, radii, origin, lo, hi, resolution / 2), origin, v_half, com_half,
         inertia_half);

  mp.mass = density * mp.volume;
  mp.centre_of_mass = com;
  mp.inertia = density * inertia;
  principal_frame(mp.inertia, mp.principal_moments, mp.principal_axes);
  mp.volume_error = std::abs(mp.volume - v_half);
  Eigen::Vector3d m_half;
  Eigen::Matrix3d a_half;
  principal_frame(density * inertia_half, m_half, a_half);
  mp.inertia_relative_error =
      ((mp.principal_moments - m_half).cwiseAbs().array() / mp.principal_moments.array())
          .maxCoeff();
  return mp;
}

}  // namespace trackbed::granular
