#pragma once
/// \file
/// Seeded, platform-independent random numbers for shape generation (DESIGN.md §3.1).
///
/// Why not std::uniform_real_distribution / std::normal_distribution: their
/// algorithms are implementation-defined, so the same seed could give other
/// stones with another standard library. std::mt19937_64's sequence is fixed
/// by the C++ standard; the conversions below are ours, so "same seed -> same
/// clump bit for bit" holds everywhere.

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace trackbed::granular {

/// Deterministic random source for polyhedra, gradation sampling and packing.
class ShapeRandom {
 public:
  /// Seeds the underlying std::mt19937_64 with `seed`.
  explicit ShapeRandom(std::uint64_t seed) : engine_(seed) {}

  /// Uniform double in [0, 1) from the top 53 bits of one 64-bit draw.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

  /// Uniform double in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  /// Standard normal deviate (Box–Muller, one of the pair used, no caching, so
  /// that the stream position depends only on the number of calls).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1], log is finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

  /// Raw 64-bit draw (e.g. to seed a child stream).
  std::uint64_t next() { return engine_(); }

  /// A well-mixed seed for the k-th child stream of `seed` (SplitMix64 finaliser),
  /// so that item k of a batch does not depend on how many items were made before.
  static std::uint64_t child_seed(std::uint64_t seed, std::uint64_t k) {
    std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (k + 1);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace trackbed::granular
