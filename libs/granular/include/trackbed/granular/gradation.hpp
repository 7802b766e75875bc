#pragma once
/// \file
/// Ballast gradation (sieve curve) and shape statistics of the stones
/// (DESIGN.md §3.1 step 1; issue 5 item 7).
///
/// Reference grading: EN 13450 railway ballast 31.5/50 mm (the "31.5/50"
/// grading of the European ballast standard), percent passing by mass:
///   sieve [mm]   63    50     40     31.5   22.4
///   band  [%]    100   70-99  30-65  1-25   0-3
///   target [%]   100   84.5   47.5   13.0   0     (band midpoints; 0 at 22.4)
/// Why this one: it is the standard grading spanning 22.4–63 mm that the
/// reference model's stones fit (mean sphere diameter 0.035 m with ~6 spheres
/// per stone means stones of about 40 mm sieve size, this grading's median).

#include <Eigen/Core>

#include <span>
#include <string>
#include <vector>

#include "trackbed/granular/clump_shape_random.hpp"

namespace trackbed::granular {

/// A sieve curve: cumulative mass fraction passing each sieve, linear between sieves.
class SieveGradation {
 public:
  /// `sieve` [m] strictly increasing (>= 2 entries), `passing` [-] the mass
  /// fraction passing each, non-decreasing, first 0 and last 1.
  /// Throws std::invalid_argument naming the bad entry.
  SieveGradation(std::string name, std::vector<double> sieve, std::vector<double> passing);

  /// EN 13450 31.5/50 mm railway ballast, band midpoints (see file comment).
  static SieveGradation en13450_31_5_50();

  [[nodiscard]] const std::string& name() const { return name_; }            ///< grading name
  [[nodiscard]] const std::vector<double>& sieve() const { return sieve_; }  ///< sieve sizes [m]
  [[nodiscard]] const std::vector<double>& passing() const { return passing_; }  ///< [-]

  /// Mass fraction passing a sieve of size `size` [m] (linear interpolation; 0
  /// below the first sieve, 1 above the last).
  [[nodiscard]] double passing_at(double size) const;

  /// Draws one stone's sieve size [m] so that a large number of draws has
  /// this curve as its *mass* distribution: within each sieve interval the
  /// mass is uniform in size, so the number density is proportional to
  /// size^-3 (stone mass ~ size^3), and intervals are drawn with their number
  /// weight (mass fraction / mean stone mass). Exact inverse-CDF sampling.
  [[nodiscard]] double sample_size(ShapeRandom& rng) const;

  /// Mean of size^3 over the number distribution of sample_size [m^3]
  /// (stones per unit solid volume follow from it).
  [[nodiscard]] double mean_size_cubed() const;

 private:
  std::string name_;
  std::vector<double> sieve_;
  std::vector<double> passing_;
  std::vector<double> number_weight_;  // per interval, normalised to sum 1
};

/// Achieved gradation: mass fraction passing each sieve of `sieves` [m] for
/// stones of sieve size `sizes` [m] and mass `masses` [kg] (a stone passes a
/// sieve when its size is <= the sieve).
std::vector<double> passing_by_mass(std::span<const double> sieves, std::span<const double> sizes,
                                    std::span<const double> masses);

/// Shape statistics of the stones: principal sizes a >= b >= c from the sieve size.
/// The intermediate size b equals the sieve size (a stone passes a square
/// aperture when its intermediate dimension fits); elongation b/a and flatness
/// c/b are normal, truncated to [min_ratio, 1]. Defaults (mean 0.72 and 0.68,
/// s.d. 0.10) are typical of crushed granite ballast, well inside the EN 13450
/// flakiness and shape-index limits.
struct ShapeStatistics {
  double elongation_mean = 0.72;  ///< mean of b/a [-]
  double elongation_sd = 0.10;    ///< standard deviation of b/a [-]
  double flatness_mean = 0.68;    ///< mean of c/b [-]
  double flatness_sd = 0.10;      ///< standard deviation of c/b [-]
  double min_ratio = 0.45;        ///< lower truncation of both ratios [-], in (0, 1)
  /// Intermediate size b per sieve size [-], > 0. 1 (default): b = sieve size.
  /// Larger values calibrate to models with bigger stones per sieve size (see
  /// docs/notes/clumps.md on the reference slice's clump count).
  double intermediate_per_sieve = 1.0;

  /// The statistics calibrated to the reference model's counts (DESIGN.md
  /// §3.1/§6: 1,727 clumps, 10,098 spheres in the 0.121 m^3 slice, i.e. a
  /// mean solid volume of about 4e-5 m^3 per stone at porosity 0.42-0.45):
  /// the default ratios with intermediate_per_sieve = 1.5. Why: drawn by
  /// number from EN 13450 31.5/50 with b = sieve size, the stones average
  /// 1.2e-5 m^3 (6-sphere clumps, 24-point hulls), which would put ~5,700
  /// clumps in the slice; the reference's stones are 1.5x larger linearly
  /// (3.4x in volume). The sieve sizes and the achieved gradation curve
  /// stay those of the named grading (nominal sizes).
  static ShapeStatistics reference_model();

  /// Principal sizes (a, b, c) [m] for sieve size `sieve_size` [m].
  /// Throws std::invalid_argument for bad statistics.
  [[nodiscard]] Eigen::Vector3d sample_dimensions(double sieve_size, ShapeRandom& rng) const;
};

}  // namespace trackbed::granular
