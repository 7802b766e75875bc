#include "trackbed/granular/gradation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace trackbed::granular {

SieveGradation::SieveGradation(std::string name, std::vector<double> sieve,
                               std::vector<double> passing)
    : name_(std::move(name)), sieve_(std::move(sieve)), passing_(std::move(passing)) {
  if (sieve_.size() < 2 || sieve_.size() != passing_.size()) {
    throw std::invalid_argument(fmt::format(
        "SieveGradation '{}': need >= 2 sieves and one passing fraction per sieve (got {} sieves, "
        "{} fractions)",
        name_, sieve_.size(), passing_.size()));
  }
  for (std::size_t i = 0; i < sieve_.size(); ++i) {
    if (!(sieve_[i] > 0.0) || (i > 0 && !(sieve_[i] > sieve_[i - 1]))) {
      throw std::invalid_argument(fmt::format(
          "SieveGradation '{}': sieve {} = {} m; sizes must be positive and strictly increasing",
          name_, i, sieve_[i]));
    }
    if (!(passing_[i] >= 0.0 && passing_[i] <= 1.0) || (i > 0 && passing_[i] < passing_[i - 1])) {
      throw std::invalid_argument(fmt::format(
          "SieveGradation '{}': passing fraction {} = {} must be in [0, 1] and non-decreasing "
          "(fractions, not percent)",
          name_, i, passing_[i]));
    }
  }
  if (passing_.front() != 0.0 || passing_.back() != 1.0) {
    throw std::invalid_argument(fmt::format(
        "SieveGradation '{}': the first sieve must pass 0 and the last 1 (got {} and {}); add a "
        "sieve below the smallest stone and one above the largest",
        name_, passing_.front(), passing_.back()));
  }
  // Number weight of interval i: mass fraction times the mean of size^-3 over a
  // mass distribution uniform in size on [d0, d1].
  double total = 0.0;
  for (std::size_t i = 0; i + 1 < sieve_.size(); ++i) {
    const double d0 = sieve_[i], d1 = sieve_[i + 1];
    const double f = passing_[i + 1] - passing_[i];
    const double w = f / (d1 - d0) * 0.5 * (1.0 / (d0 * d0) - 1.0 / (d1 * d1));
    number_weight_.push_back(w);
    total += w;
  }
  for (auto& w : number_weight_) w /= total;
}

SieveGradation SieveGradation::en13450_31_5_50() {
  return SieveGradation("EN 13450 31.5/50 railway ballast (band midpoints)",
                        {0.0224, 0.0315, 0.040, 0.050, 0.063}, {0.0, 0.13, 0.475, 0.845, 1.0});
}

double SieveGradation::passing_at(double size) const {
  if (size <= sieve_.front()) return 0.0;
  if (size >= sieve_.back()) return 1.0;
  const auto it = std::upper_bound(sieve_.begin(), sieve_.end(), size);
  const std::size_t i = static_cast<std::size_t>(it - sieve_.begin()) - 1;
  const double t = (size - sieve_[i]) / (sieve_[i + 1] - sieve_[i]);
  return passing_[i] + t * (passing_[i + 1] - passing_[i]);
}

double SieveGradation::sample_size(ShapeRandom& rng) const {
  double u = rng.uniform();
  std::size_t i = 0;
  while (i + 1 < number_weight_.size() && u >= number_weight_[i]) u -= number_weight_[i++];
  if (number_weight_[i] == 0.0) {  // rounding fell into an empty interval: take the last non-empty
    while (i > 0 && number_weight_[i] == 0.0) --i;
  }
  const double d0 = sieve_[i], d1 = sieve_[i + 1];
  const double v = rng.uniform();
  // Inverse CDF of the density ~ d^-3 on [d0, d1].
  const double inv2 = 1.0 / (d0 * d0) - v * (1.0 / (d0 * d0) - 1.0 / (d1 * d1));
  return 1.0 / std::sqrt(inv2);
}

double SieveGradation::mean_size_cubed() const {
  double m = 0.0;
  for (std::size_t i = 0; i < number_weight_.size(); ++i) {
    const double d0 = sieve_[i], d1 = sieve_[i + 1];
    // E[d^3] under density ~ d^-3 on [d0, d1]: (d1 - d0) / ((1/d0^2 - 1/d1^2) / 2).
    m += number_weight_[i] * (d1 - d0) / (0.5 * (1.0 / (d0 * d0) - 1.0 / (d1 * d1)));
  }
  return m;
}

std::vector<double> passing_by_mass(std::span<const double> sieves, std::span<const double> sizes,
                                    std::span<const double> masses) {
  if (sizes.size() != masses.size()) {
    throw std::invalid_argument(
        fmt::format("passing_by_mass: {} sizes but {} masses; give one mass per stone",
                    sizes.size(), masses.size()));
  }
  double total = 0.0;
  for (double m : masses) total += m;
  std::vector<double> out(sieves.size(), 0.0);
  if (total <= 0.0) return out;
  for (std::size_t k = 0; k < sieves.size(); ++k) {
    double pass = 0.0;
    for (std::size_t i = 0; i < sizes.size(); ++i)
      if (sizes[i] <= sieves[k]) pass += masses[i];
    out[k] = pass / total;
  }
  return out;
}

ShapeStatistics ShapeStatistics::reference_model() {
  ShapeStatistics s;
  s.intermediate_per_sieve = 1.5;
  return s;
}

Eigen::Vector3d ShapeStatistics::sample_dimensions(double sieve_size, ShapeRandom& rng) const {
  if (!(sieve_size > 0.0)) {
    throw std::invalid_argument(
        fmt::format("ShapeStatistics: sieve size must be positive, got {} m", sieve_size));
  }
  if (!(min_ratio > 0.0 && min_ratio < 1.0) || !(elongation_sd >= 0.0) || !(flatness_sd >= 0.0) ||
      !(elongation_mean > 0.0 && elongation_mean <= 1.0) ||
      !(flatness_mean > 0.0 && flatness_mean <= 1.0) || !(intermediate_per_sieve > 0.0)) {
    throw std::invalid_argument(
        "ShapeStatistics: means must be in (0, 1], standard deviations >= 0, min_ratio in "
        "(0, 1) and intermediate_per_sieve > 0");
  }
  // Truncated normal by rejection (the truncation removes little mass for the defaults).
  auto ratio = [&](double mean, double sd) {
    for (int k = 0; k < 1000; ++k) {
      const double r = mean + sd * rng.normal();
      if (r >= min_ratio && r <= 1.0) return r;
    }
    throw std::invalid_argument(fmt::format(
        "ShapeStatistics: a ratio with mean {} and s.d. {} almost never falls in [{}, 1]; "
        "choose statistics inside that range",
        mean, sd, min_ratio));
  };
  const double b = intermediate_per_sieve * sieve_size;
  const double a = b / ratio(elongation_mean, elongation_sd);
  const double c = b * ratio(flatness_mean, flatness_sd);
  return {a, b, c};
}

}  // namespace trackbed::granular
