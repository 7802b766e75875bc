#include "trackbed/continuum/discretely_supported_rail.hpp"

#include <fmt/format.h>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace trackbed::continuum {

void RailSpans::validate() const {
  if (spans < 1)
    throw std::invalid_argument(
        fmt::format("rail spans: spans = {} must be >= 1 (the number of sleeper spacings)", spans));
  if (!(sleeper_spacing > 0.0))
    throw std::invalid_argument(
        fmt::format("rail spans: sleeper_spacing s = {} m must be > 0 (a typical track: 0.6)",
                    sleeper_spacing));
  if (elements_per_span < 1)
    throw std::invalid_argument(fmt::format(
        "rail spans: elements_per_span = {} must be >= 1 (4 resolve a wheel between sleepers)",
        elements_per_span));
}

DiscretelySupportedRail::DiscretelySupportedRail(const RailSection& rail, const RailSeat& seat,
                                                 const RailSpans& spans)
    : rail_(rail), seat_(seat), spans_(spans) {
  rail_.validate();
  seat_.pad.validate();
  seat_.support.validate();
  spans_.validate();
  element_ = {spans_.sleeper_spacing / spans_.elements_per_span, rail_.bending_stiffness(),
              rail_.mass_per_length};
  const int ne = element_count();
  const Eigen::Index n = dof_count();
  std::vector<Eigen::Triplet<double>> k, m, c;
  k.reserve(16 * static_cast<std::size_t>(ne) + 4 * static_cast<std::size_t>(sleeper_count()));
  m.reserve(16 * static_cast<std::size_t>(ne) + static_cast<std::size_t>(sleeper_count()));
  append_beam_row(element_, ne, k, m);
  // Each sleeper: the pad between rail node j e and the sleeper, the support
  // between the sleeper and the ground (pad and support in series).
  auto spring = [](std::vector<Eigen::Triplet<double>>& t, Eigen::Index i, Eigen::Index j,
                   double value) {
    if (value == 0.0) return;
    t.emplace_back(i, i, value);
    t.emplace_back(j, j, value);
    t.emplace_back(i, j, -value);
    t.emplace_back(j, i, -value);
  };
  for (int j = 0; j < sleeper_count(); ++j) {
    const Eigen::Index w = 2 * static_cast<Eigen::Index>(j) * spans_.elements_per_span;
    const Eigen::Index z = sleeper_dof(j);
    spring(k, w, z, seat_.pad.stiffness);
    spring(c, w, z, seat_.pad.damping);
    k.emplace_back(z, z, seat_.support.stiffness);
    if (seat_.support.damping > 0.0) c.emplace_back(z, z, seat_.support.damping);
    m.emplace_back(z, z, seat_.support.mass);
  }
  stiffness_.resize(n, n);
  mass_.resize(n, n);
  damping_.resize(n, n);
  stiffness_.setFromTriplets(k.begin(), k.end());
  mass_.setFromTriplets(m.begin(), m.end());
  damping_.setFromTriplets(c.begin(), c.end());
}

std::pair<int, double> DiscretelySupportedRail::locate(double x) const {
  if (!(x >= 0.0 && x <= length()))
    throw std::invalid_argument(fmt::format(
        "rail: position x = {} m lies outside the rail, [0, {}] m (n = {} spans of {} m)", x,
        length(), spans_.spans, spans_.sleeper_spacing));
  const int e = std::min(static_cast<int>(std::floor(x / element_.length)), element_count() - 1);
  return {e, x - e * element_.length};
}

void DiscretelySupportedRail::add_wheel_load(double force, double x, Eigen::VectorXd& f) const {
  const auto [e, local] = locate(x);
  f.segment<4>(2 * e) += element_.point_load(force, local);
}

void DiscretelySupportedRail::add_wheel_load_slope(double force, double x,
                                                   Eigen::VectorXd& f) const {
  const auto [e, local] = locate(x);
  f.segment<4>(2 * e) += force * element_.shape_slope(local);
}

StaticRailSolution DiscretelySupportedRail::solve_static(double force, double x) const {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(dof_count());
  add_wheel_load(force, x, f);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(stiffness_);
  if (ldlt.info() != Eigen::Success)
    throw std::runtime_error("rail: the stiffness matrix is not positive definite");
  return {ldlt.solve(f), force, x};
}

double DiscretelySupportedRail::rail_deflection(const Eigen::VectorXd& u, double x) const {
  const auto [e, local] = locate(x);
  return element_.shape(local).dot(u.segment<4>(2 * e));
}

double DiscretelySupportedRail::rail_deflection(const StaticRailSolution& s, double x) const {
  const auto [e, local] = locate(x);
  const auto [load_element, load_local] = locate(s.position);
  double w = element_.shape(local).dot(s.displacement.segment<4>(2 * e));
  if (e == load_element) w += element_.clamped_deflection(s.force, load_local, local);
  return w;
}

Eigen::VectorXd DiscretelySupportedRail::rail_seat_forces(const Eigen::VectorXd& u) const {
  Eigen::VectorXd r(sleeper_count());
  for (int j = 0; j < sleeper_count(); ++j)
    r[j] = seat_.pad.stiffness *
           (u[2 * static_cast<Eigen::Index>(j) * spans_.elements_per_span] - u[sleeper_dof(j)]);
  return r;
}

Eigen::VectorXd DiscretelySupportedRail::support_forces(const Eigen::VectorXd& u) const {
  return seat_.support.stiffness * u.tail(sleeper_count());
}

double DiscretelySupportedRail::strain_energy(const Eigen::VectorXd& u) const {
  return 0.5 * u.dot(stiffness_ * u);
}

double DiscretelySupportedRail::kinetic_energy(const Eigen::VectorXd& v) const {
  return 0.5 * v.dot(mass_ * v);
}

double ContinuouslySupportedRail::wavenumber() const {
  if (!(bending_stiffness > 0.0) || !(foundation_modulus > 0.0))
    throw std::invalid_argument(fmt::format(
        "continuously supported rail: bending stiffness EI = {} N m^2 and foundation modulus k_f "
        "= {} N/m^2 must be > 0 (UIC60: 6.416e6; k_f = k_eq / s)",
        bending_stiffness, foundation_modulus));
  return std::pow(foundation_modulus / (4.0 * bending_stiffness), 0.25);
}

double ContinuouslySupportedRail::deflection(double force, double x) const {
  const double beta = wavenumber(), bx = beta * std::abs(x);
  return force * beta / (2.0 * foundation_modulus) * std::exp(-bx) * (std::cos(bx) + std::sin(bx));
}

}  // namespace trackbed::continuum
