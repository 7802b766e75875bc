// Shared by the Model sources (model*.cpp): Gauss tables, element coordinates, the element loop.
#pragma once

#include "trackbed/continuum/hex20.hpp"
#include "trackbed/continuum/mesh.hpp"

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace trackbed::continuum::model_detail {

/// Colours with fewer elements run serially: a parallel region costs more than
/// a few element kernels, above all on a loaded machine.
inline constexpr std::ptrdiff_t kMinParallelElements = 16;

using Mat3x20 = Eigen::Matrix<double, 3, 20>;
using Mat60 = Eigen::Matrix<double, 60, 60>;
using Vec60 = Eigen::Matrix<double, 60, 1>;

/// Shape functions and natural derivatives tabulated at the points of a rule.
template <std::size_t NG>
struct RuleTable {
  std::array<Eigen::Matrix<double, 20, 1>, NG> n;
  std::array<Mat3x20, NG> dn;
  std::array<double, NG> w;
  explicit RuleTable(const std::array<hex20::GaussPoint, NG>& g) {
    for (std::size_t q = 0; q < NG; ++q) {
      const auto s = hex20::shape(g[q].xi, g[q].eta, g[q].zeta);
      const auto d = hex20::shape_derivatives(g[q].xi, g[q].eta, g[q].zeta);
      for (int i = 0; i < 20; ++i) {
        n[q][i] = s[i];
        for (int k = 0; k < 3; ++k) dn[q](k, i) = d[k][i];
      }
      w[q] = g[q].weight;
    }
  }
};

inline const RuleTable<27>& table27() {
  static const RuleTable<27> t(hex20::kGauss3);
  return t;
}
inline const RuleTable<8>& table8() {
  static const RuleTable<8> t(hex20::kGauss2);
  return t;
}

/// The node coordinates of element e, one column per element node.
inline Mat3x20 element_coords(const Mesh& mesh, std::int32_t e) {
  Mat3x20 x;
  const auto& c = mesh.elements[static_cast<std::size_t>(e)];
  for (int i = 0; i < 20; ++i) x.col(i) = mesh.nodes[static_cast<std::size_t>(c[i])];
  return x;
}

/// The element loop of every assembly: the colours in turn, the elements of one
/// colour in parallel (OpenMP, static schedule; serially below
/// kMinParallelElements). Elements of a colour share no node, so body(e)'s
/// scatter-adds never collide and every sum is formed in the serial order.
template <class Body>
void for_each_coloured_element(const std::vector<std::vector<std::int32_t>>& colours, Body&& body) {
  for (const auto& elems : colours) {
    const auto count = static_cast<std::ptrdiff_t>(elems.size());
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
    for (std::ptrdiff_t k = 0; k < count; ++k) body(elems[static_cast<std::size_t>(k)]);
  }
}

}  // namespace trackbed::continuum::model_detail
