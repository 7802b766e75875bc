// Static limit load of the reference embankment (DESIGN.md §6: Drucker–Prager,
// c = 10 kPa, phi = 15 deg, trapezoid 2.5/2.0 m x 0.3 m on the elastic 4.0 x
// 0.7 m foundation), geostatic state first, then a uniform pressure on the
// whole embankment top raised in small static load steps until Newton finds
// no equilibrium. Why: the coupled track model loads that top with the
// sleeper's 75 kN over the 0.23 m slice, about 163 kPa on average; this says
// whether the embankment can carry it at all. The printed estimate is a
// layer of thickness H squeezed over its width B between rough plates,
// p = 2c (1 + B / (4H)) (phi = 0, Prandtl).
//   embankment_capacity [p_max_Pa = 80e3] [steps = 20] [columns = 20]
#include <fmt/format.h>

#include <cmath>
#include <cstdlib>
#include <exception>
#include <numbers>

#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

namespace c = trackbed::continuum;

int main(int argc, char** argv) {
  const double p_max = argc > 1 ? std::atof(argv[1]) : 80e3;  // [Pa]
  const int steps = argc > 2 ? std::atoi(argv[2]) : 20;
  const int columns = argc > 3 ? std::atoi(argv[3]) : 20;
  if (!(p_max > 0.0) || steps < 1 || columns < 4) {
    fmt::print(stderr, "usage: embankment_capacity [p_max_Pa > 0] [steps >= 1] [columns >= 4]\n");
    return 2;
  }
  c::TrackSubstructureSpec spec;  // DESIGN.md §6 geometry
  spec.nx_embankment = columns;
  spec.nx_side = std::max(1, columns / 4);
  spec.ny = 1;  // plane strain: the y-faces are rollers
  spec.nz_foundation = 4;
  spec.nz_embankment = 4;
  c::Mesh mesh = c::make_track_substructure_mesh(spec);
  c::DruckerPrager dp;
  dp.youngs_modulus = 25e6;
  dp.poisson_ratio = 0.3;
  dp.cohesion = 10e3;
  dp.friction_angle = 15.0 * std::numbers::pi / 180.0;
  const double g = 9.81;
  c::Model model(std::move(mesh), {{c::LinearElastic{300e6, 0.3}, 27e3 / g}, {dp, 20e3 / g}});
  for (const char* s : {"x_min", "x_max"}) model.fix_node_set(s, {true, false, false});
  for (const char* s : {"y_min", "y_max"}) model.fix_node_set(s, {false, true, false});
  model.fix_node_set("bottom", {false, false, true});
  const Eigen::VectorXd gravity = c::geostatic_initialize(model, Eigen::Vector3d(0, 0, -g), 2);
  Eigen::VectorXd unit = Eigen::VectorXd::Zero(gravity.size());
  model.add_face_pressure(model.face_set("embankment_top"), 1.0, unit);  // 1 Pa on the top
  c::NewtonOptions newton;
  newton.max_iterations = 40;
  newton.residual_tolerance = 1e-6;
  c::StaticSolver solver(model, newton);
  const double B = spec.embankment_top, H = spec.embankment_height;
  fmt::print("embankment top {} m x {} m high, c = 10 kPa, phi = 15 deg, {} hex20\n", B, H,
             model.mesh().elements.size());
  fmt::print("squeezed-layer estimate 2c (1 + B/4H) = {:.1f} kPa\n",
             2e-2 * (1 + B / (4 * H)) * 1e3);
  double last_ok = 0.0;
  for (int k = 1; k <= steps; ++k) {
    const double p = p_max * k / steps;
    try {
      solver.solve(gravity + p * unit, 1);
    } catch (const std::exception& e) {
      fmt::print("p = {:6.1f} kPa: no equilibrium ({})\n", p / 1e3, e.what());
      break;
    }
    const Eigen::VectorXd& u = solver.displacement();
    double settlement = 0.0;
    for (Eigen::Index i = 2; i < u.size(); i += 3) settlement = std::max(settlement, -u[i]);
    fmt::print("p = {:6.1f} kPa  largest settlement {:.3f} mm\n", p / 1e3, 1e3 * settlement);
    last_ok = p;
  }
  fmt::print(
      "limit pressure between {:.1f} and {:.1f} kPa; the track slice puts 75 kN / (2.0 m "
      "x 0.23 m) = 163 kPa on this top\n",
      last_ok / 1e3, (last_ok + p_max / steps) / 1e3);
  return 0;
}
