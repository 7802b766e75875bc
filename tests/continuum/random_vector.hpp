#pragma once
// Test-only: a reproducible vector of uniform values in [-1, 1).

#include <Eigen/Dense>

#include <random>

namespace trackbed::continuum::test {

/// n values uniform in [-1, 1), the same for the same seed.
inline Eigen::VectorXd random_vector(Eigen::Index n, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  Eigen::VectorXd x(n);
  for (Eigen::Index i = 0; i < n; ++i) x[i] = d(gen);
  return x;
}

}  // namespace trackbed::continuum::test
