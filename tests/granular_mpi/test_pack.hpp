// A test bed for the decomposition: clumps on a jittered lattice, long in x, in a box of
// five plane walls (floor, four sides), built identically into a serial Engine and a
// SlabEngine (same calls, same order).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <span>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

namespace trackbed::granular_mpi::test {

struct PackSpec {
  int nx = 15, ny = 4, nz = 5;  // lattice [-]
  double spacing = 0.026;       // lattice spacing [m]
  double jitter = 0.002;        // centre jitter amplitude [m]
  double speed = 0.0;           // random initial velocity amplitude per component [m/s]
  double youngs_modulus = 5e6;  // [Pa]: soft, for a larger time step
  std::uint64_t seed = 7;
};

// An asymmetric 3-sphere clump (radius 0.01 m class, bounding radius 0.0185 m).
inline granular::ClumpTemplate three_sphere(double r, double density) {
  const double m = 3 * 4.0 / 3.0 * 3.141592653589793 * r * r * r * density;
  return granular::ClumpTemplate::from_principal(
      {Eigen::Vector3d(0.8 * r, -0.3 * r, 0), Eigen::Vector3d(-0.8 * r, -0.3 * r, 0),
       Eigen::Vector3d(0, 0.6 * r, 0)},
      {r, r, 0.8 * r}, m, Eigen::Vector3d(0.9, 1.2, 1.9) * m * r * r * 0.4);
}

// Adds the bed to `eng` (granular::Engine or SlabEngine: the same calls); with `from`
// (one per lattice site, in the lattice's order), its clumps start there instead.
template <class E>
void build_pack(E& eng, const PackSpec& p, std::span<const granular::ClumpInit> from = {}) {
  granular::Material m;
  m.youngs_modulus = p.youngs_modulus;
  m.restitution = 0.4;
  m.friction = 0.5;
  eng.add_material(m);
  const int t3 = eng.add_template(three_sphere(0.01, m.density));
  const int t1 = eng.add_template(granular::ClumpTemplate::sphere(0.009, m.density));
  std::mt19937_64 rng(p.seed);
  // Uniform in [-1, 1) from the raw 64-bit stream (the same on every platform).
  auto u = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-52 - 1.0; };
  for (int i = 0; i < p.nx; ++i)
    for (int j = 0; j < p.ny; ++j)
      for (int k = 0; k < p.nz; ++k) {
        granular::ClumpInit init;
        init.position =
            Eigen::Vector3d(p.spacing * (i + 0.5), p.spacing * (j + 0.5), p.spacing * (k + 0.5)) +
            p.jitter * Eigen::Vector3d(u(), u(), u());
        init.orientation = Eigen::Quaterniond(u(), u(), u(), u()).normalized();
        init.velocity = p.speed * Eigen::Vector3d(u(), u(), u());
        init.angular_velocity = 10.0 * p.speed * Eigen::Vector3d(u(), u(), u());
        const auto site = static_cast<std::size_t>((i * p.ny + j) * p.nz + k);
        eng.add_clump((i + j + k) % 3 == 0 ? t1 : t3, from.empty() ? init : from[site]);
      }
  const double lx = p.spacing * p.nx, ly = p.spacing * p.ny;
  using granular::PlaneWall;
  eng.add_boundary(std::make_shared<PlaneWall>("floor", Eigen::Vector3d(0, 0, 0.004),
                                               Eigen::Vector3d::UnitZ(), 0));
  eng.add_boundary(
      std::make_shared<PlaneWall>("x0", Eigen::Vector3d(0.004, 0, 0), Eigen::Vector3d::UnitX(), 0));
  eng.add_boundary(std::make_shared<PlaneWall>("x1", Eigen::Vector3d(lx - 0.004, 0, 0),
                                               -Eigen::Vector3d::UnitX(), 0));
  eng.add_boundary(
      std::make_shared<PlaneWall>("y0", Eigen::Vector3d(0, 0.004, 0), Eigen::Vector3d::UnitY(), 0));
  eng.add_boundary(std::make_shared<PlaneWall>("y1", Eigen::Vector3d(0, ly - 0.004, 0),
                                               -Eigen::Vector3d::UnitY(), 0));
}

}  // namespace trackbed::granular_mpi::test
