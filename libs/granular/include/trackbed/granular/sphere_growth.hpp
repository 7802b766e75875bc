#pragma once
/// \file
/// Filling a convex polyhedron with overlapping spheres by growth and
/// relaxation (DESIGN.md §3.1 steps 2–3).
///
/// 1. Lattice: a cubic lattice centred on the polyhedron's centroid; spheres
///    whose centres lie inside are kept. The spacing h is chosen so that the
///    number kept is as close as possible to the requested N (a scan of h
///    around cbrt(V/N)); the seeds start with the diameter of DESIGN.md §3.1,
///    D = (1/4) cbrt(a b c / N), or smaller where a face is nearer.
/// 2. Damped cycling, per cycle (Jacobi updates, so the result does not depend
///    on the sphere order):
///      a. trial growth r~_i = (1 + g) r_i;
///      b. faces push inward: every face with n.x + r~ > d moves the centre by
///         -face_push * (n.x + r~ - d) n (all faces summed);
///      c. relaxation between spheres: a pair whose centre distance s is below
///         spacing * (r_i + r_j) is pushed apart, each by
///         relaxation * (spacing (r_i + r_j) - s) / 2 (spheres may overlap,
///         but not collapse onto one another);
///      d. the radius becomes min(r~_i, inscribed radius at the new centre),
///         so a sphere never pokes out of a face.
///    Damping: face_push and relaxation are scaled by a step factor that
///    halves whenever the last 50 cycles were an oscillation (centre path
///    length > 4 x net displacement): same fixed point, no limit cycles.
///    At the fixed point each sphere is a maximal ball at its centre (touches
///    a face) and the face pushes balance the pair relaxation.
/// 3. Convergence criterion: the cycle stops when, for `settled_cycles`
///    consecutive cycles, max_i |dr_i| and max_i |dx_i| are both below
///    tolerance * (mean radius); otherwise after max_cycles with converged = false.
/// 4. Dropping: spheres with radius below min_radius_fraction * (mean radius)
///    are removed (they set the time step, eq. (7), and add little volume),
///    and so is any sphere entirely inside another one.

#include <Eigen/Core>

#include <vector>

#include "trackbed/granular/polyhedron.hpp"

namespace trackbed::granular {

/// Controls of the growth process (see file comment for the meaning).
struct SphereGrowthParams {
  int target_spheres = 6;  ///< requested number N of spheres [-], >= 1
  double growth = 0.02;    ///< relative trial growth g per cycle [-], in (0, 0.5]
  double face_push = 0.5;  ///< fraction of a face violation removed per cycle [-], (0, 1]
  double relaxation =
      0.25;  ///< fraction of a pair's excess overlap removed per cycle [-], (0, 0.5]
  /// Minimum centre distance / (r_i + r_j) [-], in [0, 1). Default 0.45: over
  /// 40 stones of the EN 13450 31.5/50 grading (N = 6) it gives the same
  /// volume ratio as 0.6 (0.644 vs 0.645) with 10 % larger spheres (mean
  /// diameter 0.51 b vs 0.46 b) and a narrower radius spread; 0.3 lets the
  /// spheres crowd onto the stone's medial axis and the ratio falls to 0.60.
  double spacing = 0.45;
  double tolerance = 1e-6;  ///< convergence threshold relative to the mean radius [-]
  int settled_cycles = 20;  ///< consecutive quiet cycles needed [-]
  int max_cycles = 20000;   ///< hard limit on cycles [-]
  /// Spheres smaller than this fraction of the mean radius are dropped after
  /// growth [-]; default 0.4: below that a sphere adds typically < 2 % of the
  /// volume but would cut the stable time step, eq. (7), by more than half.
  double min_radius_fraction = 0.4;
  /// How far a sphere may poke out beyond a face, as a fraction of the
  /// smallest polyhedron size c [-], in [0, 0.25]. The faces push (step 2b)
  /// and the radius clamp (step 2d) act on n.x + r - d - t, t = this * c.
  /// 0 keeps every sphere strictly inside.
  double protrusion_tolerance = 0.0;
};

/// Outcome of growing spheres in one polyhedron.
struct GrownSpheres {
  std::vector<Eigen::Vector3d> centre;  ///< final sphere centres [m] (polyhedron frame)
  std::vector<double> radius;           ///< final radii [m]
  int lattice_spheres = 0;              ///< spheres kept from the lattice [-]
  double lattice_spacing = 0.0;         ///< chosen lattice spacing h [m]
  double seed_diameter = 0.0;           ///< D = (1/4) cbrt(a b c / N) [m]
  int cycles = 0;                       ///< growth cycles run [-]
  bool converged = false;               ///< the convergence criterion was met
  /// Spheres removed by the minimum-radius rule or for lying inside another.
  std::vector<Eigen::Vector3d> dropped_centre;
  std::vector<double> dropped_radius;  ///< radii of the dropped spheres [m]
};

/// Grows spheres inside `poly` whose maximal lengths along x, y, z are
/// `dims` = (a, b, c) [m]. Deterministic (no randomness involved).
/// Throws std::invalid_argument for bad params.
GrownSpheres grow_spheres(const ConvexPolyhedron& poly, const Eigen::Vector3d& dims,
                          const SphereGrowthParams& params);

}  // namespace trackbed::granular
