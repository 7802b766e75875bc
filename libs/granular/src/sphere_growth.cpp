#include "trackbed/granular/sphere_growth.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace trackbed::granular {

namespace {

void validate(const SphereGrowthParams& p) {
  auto bad = [](const char* name, double v, const char* range) {
    throw std::invalid_argument(fmt::format(
        "grow_spheres: SphereGrowthParams::{} = {} is out of range; use {}", name, v, range));
  };
  if (p.target_spheres < 1) bad("target_spheres", p.target_spheres, ">= 1");
  if (!(p.growth > 0.0 && p.growth <= 0.5)) bad("growth", p.growth, "(0, 0.5]");
  if (!(p.face_push > 0.0 && p.face_push <= 1.0)) bad("face_push", p.face_push, "(0, 1]");
  if (!(p.relaxation > 0.0 && p.relaxation <= 0.5)) bad("relaxation", p.relaxation, "(0, 0.5]");
  if (!(p.spacing >= 0.0 && p.spacing < 1.0)) bad("spacing", p.spacing, "[0, 1)");
  if (!(p.tolerance > 0.0)) bad("tolerance", p.tolerance, "> 0");
  if (p.settled_cycles < 1) bad("settled_cycles", p.settled_cycles, ">= 1");
  if (p.max_cycles < 1) bad("max_cycles", p.max_cycles, ">= 1");
  if (!(p.min_radius_fraction >= 0.0 && p.min_radius_fraction < 1.0))
    bad("min_radius_fraction", p.min_radius_fraction, "[0, 1)");
  if (!(p.protrusion_tolerance >= 0.0 && p.protrusion_tolerance <= 0.25))
    bad("protrusion_tolerance", p.protrusion_tolerance, "[0, 0.25]");
}

// Lattice sites inside `poly` for spacing h, centred on `centre`.
std::vector<Eigen::Vector3d> lattice_sites(const ConvexPolyhedron& poly,
                                           const Eigen::Vector3d& centre, const Eigen::Vector3d& lo,
                                           const Eigen::Vector3d& hi, double h) {
  std::vector<Eigen::Vector3d> sites;
  Eigen::Vector3i kmin, kmax;
  for (int d = 0; d < 3; ++d) {
    kmin[d] = static_cast<int>(std::floor((lo[d] - centre[d]) / h)) - 1;
    kmax[d] = static_cast<int>(std::ceil((hi[d] - centre[d]) / h)) + 1;
  }
  for (int i = kmin.x(); i <= kmax.x(); ++i)
    for (int j = kmin.y(); j <= kmax.y(); ++j)
      for (int k = kmin.z(); k <= kmax.z(); ++k) {
        const Eigen::Vector3d x = centre + h * Eigen::Vector3d(i, j, k);
        if (poly.plane_distance(x) < 0.0) sites.push_back(x);
      }
  return sites;
}

}  // namespace

GrownSpheres grow_spheres(const ConvexPolyhedron& poly, const Eigen::Vector3d& dims,
                          const SphereGrowthParams& params) {
  validate(params);
  if (poly.faces().size() < 4) {
    throw std::invalid_argument("grow_spheres: the polyhedron has fewer than 4 faces (empty?)");
  }
  if (!(dims.minCoeff() > 0.0)) {
    throw std::invalid_argument("grow_spheres: dims (a, b, c) must be positive [m]");
  }
  GrownSpheres out;
  const int n_target = params.target_spheres;
  out.seed_diameter = 0.25 * std::cbrt(dims.prod() / n_target);

  // 1. Lattice: scan h around cbrt(V / N) for the count closest to N
  //    (ties: the spacing closest to the nominal one).
  const double volume = poly.volume();
  const Eigen::Vector3d centre = poly.centroid();
  const auto [lo, hi] = poly.bounding_box();
  const double h0 = std::cbrt(volume / n_target);
  std::vector<Eigen::Vector3d> best;
  double best_h = h0;
  int best_miss = -1;
  double best_dev = 0.0;
  for (int step = 0; step <= 60; ++step) {
    const double h = h0 * std::pow(2.0, (step - 30) / 60.0);  // 0.71 h0 .. 1.41 h0
    auto sites = lattice_sites(poly, centre, lo, hi, h);
    if (sites.empty()) continue;
    const int miss = std::abs(static_cast<int>(sites.size()) - n_target);
    const double dev = std::abs(std::log(h / h0));
    if (best_miss < 0 || miss < best_miss || (miss == best_miss && dev < best_dev)) {
      best = std::move(sites);
      best_h = h;
      best_miss = miss;
      best_dev = dev;
    }
  }
  if (best.empty()) best.push_back(centre);  // a tiny or needle-like polyhedron: one seed
  out.lattice_spacing = best_h;
  out.lattice_spheres = static_cast<int>(best.size());

  const std::size_t n = best.size();
  std::vector<Eigen::Vector3d> x = best;
  std::vector<double> r(n);
  // Allowed protrusion t [m] beyond a face (0: strictly inside).
  const double t_out = params.protrusion_tolerance * dims.minCoeff();
  for (std::size_t i = 0; i < n; ++i) {
    r[i] = std::min(0.5 * out.seed_diameter, 0.999 * poly.inscribed_radius(x[i]) + t_out);
  }

  // 2. Damped cycling.
  std::vector<Eigen::Vector3d> dx(n);
  std::vector<double> rt(n);
  int quiet = 0;
  const auto& faces = poly.faces();
  // Damping: the push factors are scaled by `step`, halved whenever the last
  // kDampingPeriod cycles were an oscillation (path length of the centres
  // more than 4 times their net displacement). Scaling face_push and
  // relaxation together leaves the fixed point unchanged but removes the
  // limit cycles a sphere wedged in a corner can otherwise enter.
  constexpr int kDampingPeriod = 50;
  constexpr int kAnnealStart = 4000;
  constexpr int kAnnealPeriod = 1000;
  double step = 1.0;
  std::vector<Eigen::Vector3d> x_period = x;
  double path = 0.0;
  for (int cycle = 1; cycle <= params.max_cycles; ++cycle) {
    if (cycle % kDampingPeriod == 0) {
      double net = 0.0;
      for (std::size_t i = 0; i < n; ++i) net += (x[i] - x_period[i]).norm();
      if (path > 4.0 * net && step > 1.0 / 1024.0) step *= 0.5;
      // Annealing: a stone whose equilibria form a continuous family (two
      // spheres sliding along a shared edge) drifts slowly without
      // oscillating; halving the step every kAnnealPeriod cycles after the
      // first kAnnealStart makes the cycle a contraction so it always meets the
      // criterion, moving the drift by less than 2 x its rate x kAnnealPeriod.
      if (cycle > kAnnealStart && cycle % kAnnealPeriod == 0) step *= 0.5;
      x_period = x;
      path = 0.0;
    }
    const double face_push = step * params.face_push;
    const double relaxation = step * params.relaxation;
    for (std::size_t i = 0; i < n; ++i) {
      rt[i] = (1.0 + params.growth) * r[i];
      Eigen::Vector3d push = Eigen::Vector3d::Zero();
      for (const auto& f : faces) {
        const double v = f.normal.dot(x[i]) + rt[i] - f.offset - t_out;
        if (v > 0.0) push -= (face_push * v) * f.normal;
      }
      dx[i] = push;
    }
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) {
        Eigen::Vector3d e = x[j] - x[i];
        const double s = e.norm();
        const double smin = params.spacing * (rt[i] + rt[j]);
        if (s >= smin) continue;
        // Coincident centres: separate along a fixed axis (deterministic).
        e = s > 1e-15 * smin ? Eigen::Vector3d(e / s) : Eigen::Vector3d::UnitX();
        const double p = 0.5 * relaxation * (smin - s);
        dx[i] -= p * e;
        dx[j] += p * e;
      }
    }
    double rsum = 0.0, max_dr = 0.0, max_dx = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      x[i] += dx[i];
      const double rn = std::max(0.0, std::min(rt[i], poly.inscribed_radius(x[i]) + t_out));
      max_dr = std::max(max_dr, std::abs(rn - r[i]));
      max_dx = std::max(max_dx, dx[i].norm());
      path += dx[i].norm();
      r[i] = rn;
      rsum += rn;
    }
    out.cycles = cycle;
    const double tol = params.tolerance * rsum / static_cast<double>(n);
    quiet = (max_dr < tol && max_dx < tol) ? quiet + 1 : 0;
    if (quiet >= params.settled_cycles) {
      out.converged = true;
      break;
    }
  }

  // 4. Dropping: contained spheres, then the minimum-radius rule.
  std::vector<char> keep(n, 1);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n && keep[i]; ++j) {
      if (i == j || !keep[j]) continue;
      const double s = (x[i] - x[j]).norm();
      // i inside j (ties: keep the lower index).
      if (s + r[i] < r[j] || (s + r[i] <= r[j] && r[i] == r[j] && i > j)) keep[i] = 0;
    }
  }
  double rsum = 0.0;
  int kept = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (keep[i]) {
      rsum += r[i];
      ++kept;
    }
  const double rmin = params.min_radius_fraction * rsum / std::max(1, kept);
  const std::size_t largest =
      static_cast<std::size_t>(std::max_element(r.begin(), r.end()) - r.begin());
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i] && r[i] < rmin && i != largest) keep[i] = 0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i]) {
      out.centre.push_back(x[i]);
      out.radius.push_back(r[i]);
    } else {
      out.dropped_centre.push_back(x[i]);
      out.dropped_radius.push_back(r[i]);
    }
  }
  return out;
}

}  // namespace trackbed::granular
