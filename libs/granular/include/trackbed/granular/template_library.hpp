#pragma once
/// \file
/// A library of generated clump shapes (issue 5 item 5): generate K stones
/// from a gradation, save them once, load them in later runs.
///
/// File format (text, UTF-8, one record per line, '#' starts a comment line):
///   trackbed-clump-library 1          <- magic and format version
///   shapes K
///   shape SPHERES SIEVE VOLUME VOLUME_ERROR I1 I2 I3 A B C   (repeated K times, each followed by)
///   s X Y Z R                         <- SPHERES lines: centre [m], radius [m] (principal frame)
///   poly NV NF
///   v X Y Z                           <- NV polyhedron vertices [m] (principal frame)
///   f K I0 I1 ... I(K-1)              <- NF faces: vertex count then vertex indices (CCW outside)
///   quality RATIO PROTRUSION CONVERGED CYCLES DROPPED DROPPED_VOL DROPPED_INERTIA
///   end
/// I1..I3: principal moments per unit density [m^5]; A, B, C: polyhedron
/// sizes [m]. Numbers are written in the shortest form that reads back to the
/// same double, so save -> load is exact.

#include <cstdint>
#include <string>
#include <vector>

#include "trackbed/granular/clump_shape.hpp"
#include "trackbed/granular/clump_template.hpp"
#include "trackbed/granular/gradation.hpp"

namespace trackbed::granular {

/// Current version of the template library file format.
inline constexpr int kTemplateLibraryVersion = 1;

/// A set of clump shapes that runs reuse.
struct TemplateLibrary {
  std::vector<ClumpShape> shapes;  ///< the stones, each in its principal frame

  /// Writes the library to `path` (format in the file comment), atomically
  /// (core::write_file_atomically: a failed write keeps the previous file). Throws
  /// core::FileWriteError (a std::runtime_error) naming the file and the reason.
  void save(const std::string& path) const;
  /// Reads a library written by save(). Throws std::runtime_error naming the
  /// file, line and what is wrong (bad magic, unsupported version, bad number).
  static TemplateLibrary load(const std::string& path);

  /// Sphere count over all shapes divided by the number of shapes [-].
  [[nodiscard]] double mean_spheres() const;
  /// Mean sphere diameter over all spheres of all shapes [m].
  [[nodiscard]] double mean_sphere_diameter() const;
};

/// Generates `count` stones: sieve size from `gradation`, sizes from `stats`,
/// shape from `params`. Stone k uses the random stream child_seed(seed, k), so
/// the library is the same for every thread count (OpenMP over stones).
TemplateLibrary generate_template_library(int count, const SieveGradation& gradation,
                                          const ShapeStatistics& stats,
                                          const ClumpGenerationParams& params, std::uint64_t seed);

/// The engine's ClumpTemplate of `shape` for `density` [kg/m^3] and material
/// index `material`: mass = density V, principal moments = density I.
ClumpTemplate to_clump_template(const ClumpShape& shape, double density, int material = 0);

}  // namespace trackbed::granular
