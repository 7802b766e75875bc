#pragma once
/// \file
/// The [fem] section of a scenario, typed: the FEM-only model from primitives
/// (scenario.kind = "fem"): a structured hex20 block, the loaded patch of its
/// top face and point probes. The loader (scenario.cpp) fills it from the
/// validated table; the schema (scenario_schema.cpp) holds the keys' units,
/// ranges and defaults.

#include <Eigen/Core>

#include <array>
#include <string>
#include <vector>

namespace trackbed::app {

/// [fem.block]: the block [0, size].
struct FemBlock {
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  ///< edge lengths along x, y, z [m]
  /// Elements along x, y, z [-] (a float array in the file; the model takes
  /// the integer part).
  std::array<double, 3> elements{};
  std::string material;  ///< material name (in [materials])
};

/// One [[fem.probe]]: displacement and stress at a point, as CSV columns.
struct FemProbe {
  std::string name;                                 ///< column prefix
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< physical point [m]
};

/// [fem]: the FEM-only model (bottom fixed in z, sides per [boundary], the
/// load history as a uniform pressure on `load_patch`).
struct FemPrimitives {
  FemBlock block;
  /// Top patch [x0, x1, y0, y1] carrying the load [m]; an empty patch
  /// (x1 <= x0 or y1 <= y0): the whole top face.
  std::array<double, 4> load_patch{};
  bool gravity = false;          ///< self-weight (geostatic start)
  double rayleigh_alpha = 0.0;   ///< Rayleigh mass damping [1/s]
  double rayleigh_beta = 0.0;    ///< Rayleigh stiffness damping [s]
  std::vector<FemProbe> probes;  ///< [[fem.probe]], in file order
};

}  // namespace trackbed::app
