#include "trackbed/continuum/hermite_beam.hpp"

#include <utility>

namespace trackbed::continuum {

Eigen::Matrix4d HermiteBeam::stiffness() const {
  const double l = length, c = bending_stiffness / (l * l * l);
  Eigen::Matrix4d k;
  k << 12.0, 6.0 * l, -12.0, 6.0 * l,               //
      6.0 * l, 4.0 * l * l, -6.0 * l, 2.0 * l * l,  //
      -12.0, -6.0 * l, 12.0, -6.0 * l,              //
      6.0 * l, 2.0 * l * l, -6.0 * l, 4.0 * l * l;
  return c * k;
}

Eigen::Matrix4d HermiteBeam::consistent_mass() const {
  const double l = length, c = mass_per_length * l / 420.0;
  Eigen::Matrix4d m;
  m << 156.0, 22.0 * l, 54.0, -13.0 * l,              //
      22.0 * l, 4.0 * l * l, 13.0 * l, -3.0 * l * l,  //
      54.0, 13.0 * l, 156.0, -22.0 * l,               //
      -13.0 * l, -3.0 * l * l, -22.0 * l, 4.0 * l * l;
  return c * m;
}

Eigen::Vector4d HermiteBeam::shape(double x) const {
  const double l = length, s = x / l, s2 = s * s, s3 = s2 * s;
  return {1.0 - 3.0 * s2 + 2.0 * s3, l * (s - 2.0 * s2 + s3), 3.0 * s2 - 2.0 * s3, l * (s3 - s2)};
}

Eigen::Vector4d HermiteBeam::shape_slope(double x) const {
  const double l = length, s = x / l, s2 = s * s;
  return {6.0 * (s2 - s) / l, 1.0 - 4.0 * s + 3.0 * s2, 6.0 * (s - s2) / l, 3.0 * s2 - 2.0 * s};
}

double HermiteBeam::clamped_deflection(double force, double a, double x) const {
  const double l = length;
  double b = l - a;
  if (x > a) {  // mirror: measure from node 2, the load at b from it
    x = l - x;
    std::swap(a, b);
  }
  return force * b * b * x * x * (3.0 * a * l - (3.0 * a + b) * x) /
         (6.0 * bending_stiffness * l * l * l);
}

void append_beam_row(const HermiteBeam& element, int elements,
                     std::vector<Eigen::Triplet<double>>& stiffness,
                     std::vector<Eigen::Triplet<double>>& mass) {
  const Eigen::Matrix4d ke = element.stiffness(), me = element.consistent_mass();
  for (int e = 0; e < elements; ++e)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        stiffness.emplace_back(2 * e + a, 2 * e + b, ke(a, b));
        mass.emplace_back(2 * e + a, 2 * e + b, me(a, b));
      }
}

}  // namespace trackbed::continuum
