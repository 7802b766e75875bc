#include "trackbed/coupling/rail_on_sleepers.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <utility>

#include "trackbed/core/binary_io.hpp"

namespace trackbed::coupling {

void SleeperLayout::validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("sleeper layout: " + what);
  };
  if (sleepers < 2)
    fail(fmt::format("sleepers = {} must be >= 2 (the rail spans between sleepers)", sleepers));
  if (!(sleeper_spacing > 0.0) || !std::isfinite(sleeper_spacing))
    fail(fmt::format("sleeper_spacing s = {} m must be > 0 (a typical track: 0.6)",
                     sleeper_spacing));
  if (elements_per_span < 1)
    fail(fmt::format("elements_per_span = {} must be >= 1 (4 resolve a wheel between sleepers)",
                     elements_per_span));
  if (!seat_point.allFinite())
    fail(fmt::format("seat_point ({}, {}, {}) m must be finite", seat_point.x(), seat_point.y(),
                     seat_point.z()));
  if (!std::isfinite(rail_gravity))
    fail(fmt::format("rail_gravity = {} m/s^2 must be finite (9.81, or 0)", rail_gravity));
  if (!(time_step > 0.0) || !std::isfinite(time_step))
    fail(fmt::format("time_step dt = {} s must be > 0 (the DEM engine's step)", time_step));
  if (end_seats < 0)
    fail(fmt::format(
        "end_seats = {} must be >= 0 (the rail's extension beyond each end sleeper: 0, or "
        "ceil(2.5 m / s) for the section's ends)",
        end_seats));
  if (end_seats > 0) try {
      end_support.validate();
    } catch (const std::invalid_argument& e) {
      fail(std::string("end_support: ") + e.what());
    }
}

WheelLoad WheelLoad::rolling(double start, double speed, double force) {
  return {[start, speed](double t) { return start + speed * t; },
          [force](double /*t*/) { return force; }};
}

RailOnSleepers::RailOnSleepers(const continuum::RailSection& rail, const continuum::RailPad& pad,
                               const SleeperLayout& layout,
                               std::vector<std::shared_ptr<granular::RigidWall>> sleepers,
                               std::vector<WheelLoad> wheels, double time)
    : rail_(rail),
      pad_(pad),
      layout_(layout),
      sleepers_(std::move(sleepers)),
      wheels_(std::move(wheels)),
      dt_(layout.time_step),
      time_(time) {
  rail_.validate();
  pad_.validate();
  layout_.validate();
  const int n = layout_.sleepers;
  if (static_cast<int>(sleepers_.size()) != n)
    throw std::invalid_argument(fmt::format(
        "rail on sleepers: {} sleeper bodies given for sleepers = {}", sleepers_.size(), n));
  for (int j = 0; j < n; ++j)
    if (!sleepers_[static_cast<std::size_t>(j)])
      throw std::invalid_argument(fmt::format("rail on sleepers: sleeper {} is null", j));
  for (std::size_t w = 0; w < wheels_.size(); ++w)
    if (!wheels_[w].position || !wheels_[w].force)
      throw std::invalid_argument(
          fmt::format("rail on sleepers: wheel {} lacks its position x(t) or force P(t)", w));
  const double s = layout_.sleeper_spacing;
  auto seat_point = [&](int j) {
    const granular::RigidPose& p = sleepers_[static_cast<std::size_t>(j)]->pose();
    return Eigen::Vector3d(p.position + p.orientation * layout_.seat_point);
  };
  for (int j = 1; j < n; ++j) {
    const double d = (seat_point(j) - seat_point(j - 1)).head<2>().norm();
    if (!(std::abs(d - s) <= 1e-6 * s))
      throw std::invalid_argument(fmt::format(
          "rail on sleepers: sleeper {}'s seat point lies {} m from sleeper {}'s horizontally, "
          "not sleeper_spacing s = {} m: place the sleepers s apart along the rail",
          j, d, j - 1, s));
  }

  const int e = layout_.elements_per_span, m = layout_.end_seats;
  const int ne = element_count();
  // The rail's DOFs, then the extension's sleepers (file comment).
  const Eigen::Index ndof = 2 * static_cast<Eigen::Index>(ne + 1) + 2 * m;
  element_ = {s / e, rail_.bending_stiffness(), rail_.mass_per_length};
  std::vector<Eigen::Triplet<double>> kt, mt, ct;
  kt.reserve(16 * static_cast<std::size_t>(ne));
  mt.reserve(16 * static_cast<std::size_t>(ne));
  continuum::append_beam_row(element_, ne, kt, mt);
  weight_ = Eigen::VectorXd::Zero(ndof);
  // Consistent nodal loads of the uniform weight q = m g: q L (1/2, L/12, 1/2, -L/12).
  const double q = rail_.mass_per_length * layout_.rail_gravity, l = element_.length;
  const Eigen::Vector4d we(0.5 * q * l, q * l * l / 12.0, 0.5 * q * l, -q * l * l / 12.0);
  for (int el = 0; el < ne; ++el) weight_.segment<4>(2 * el) += we;
  k_beam_.resize(ndof, ndof);
  k_beam_.setFromTriplets(kt.begin(), kt.end());
  m_beam_.resize(ndof, ndof);
  m_beam_.setFromTriplets(mt.begin(), mt.end());
  // The pads: a spring and a dashpot from each seat node to the moving lower end
  // (its motion enters the right-hand side).
  for (int j = 0; j < n; ++j) {
    kt.emplace_back(seat_dof(j), seat_dof(j), pad_.stiffness);
    if (pad_.damping > 0.0) ct.emplace_back(seat_dof(j), seat_dof(j), pad_.damping);
  }
  // The extension's seats: the pad between rail node and sleeper, the sleeper's
  // mass, its support to the ground (continuum::DiscretelySupportedRail's seat).
  const continuum::SleeperSupport& support = layout_.end_support;
  for (int k = 0; k < 2 * m; ++k) {
    const Eigen::Index r = end_rail_dof(k), z = end_sleeper_dof(k);
    auto seat = [r, z](std::vector<Eigen::Triplet<double>>& t, double pad_part,
                       double support_part) {
      if (pad_part > 0.0) {
        t.emplace_back(r, r, pad_part);
        t.emplace_back(r, z, -pad_part);
        t.emplace_back(z, r, -pad_part);
        t.emplace_back(z, z, pad_part);
      }
      if (support_part > 0.0) t.emplace_back(z, z, support_part);
    };
    seat(kt, pad_.stiffness, support.stiffness);
    seat(ct, pad_.damping, support.damping);
    mt.emplace_back(z, z, support.mass);
  }
  k_.resize(ndof, ndof);
  m_.resize(ndof, ndof);
  c_.resize(ndof, ndof);
  k_.setFromTriplets(kt.begin(), kt.end());
  m_.setFromTriplets(mt.begin(), mt.end());
  c_.setFromTriplets(ct.begin(), ct.end());

  for (auto* x : {&u_, &v_, &a_, &f_wheels_, &f_new_, &rhs_, &scratch_, &u_new_, &a_new_, &v_new_})
    *x = Eigen::VectorXd::Zero(ndof);
  for (auto* x : {&seat_height0_, &z_, &zdot_, &seat_force_, &z_new_, &zdot_new_})
    *x = Eigen::VectorXd::Zero(n);
  end_force_ = Eigen::VectorXd::Zero(2 * m);
  for (int j = 0; j < n; ++j) seat_height0_[j] = seat_point(j).z();
  // The pads, vertical (world z up), unstretched now; anchors by set_anchors.
  for (int j = 0; j < n; ++j) {
    granular::SpringDashpotLoad load;
    load.point_body = layout_.seat_point;
    load.direction = Eigen::Vector3d::UnitZ();
    load.stiffness = pad_.stiffness;
    load.damping = pad_.damping;
    load.anchor = seat_height0_[j];
    pad_load_.push_back(sleepers_[static_cast<std::size_t>(j)]->add_spring_dashpot(load));
  }
  read_seats(z_, zdot_);
  assemble_wheels(time_, f_wheels_);
  // a_0 from the balance at t_0: M a_0 = f_0 - K u_0 - C v_0 + (the pads' lower ends).
  rhs_ = f_wheels_ + weight_;
  for (int j = 0; j < n; ++j) rhs_[seat_dof(j)] += pad_.stiffness * z_[j] + pad_.damping * zdot_[j];
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> mass_solver(m_);
  if (mass_solver.info() != Eigen::Success)
    throw std::runtime_error("rail on sleepers: the rail's mass matrix is not positive definite");
  a_ = mass_solver.solve(rhs_);
  factorise();
  update_seat_forces();
  set_anchors();
}

void RailOnSleepers::factorise() {
  const double a0 = 4.0 / (dt_ * dt_), a1 = 2.0 / dt_;
  const Eigen::SparseMatrix<double> effective = k_ + a1 * c_ + a0 * m_;
  solver_.compute(effective);
  if (solver_.info() != Eigen::Success)
    throw std::runtime_error(fmt::format(
        "rail on sleepers: K + 2 C / dt + 4 M / dt^2 is not positive definite (dt = {} s)", dt_));
}

void RailOnSleepers::set_time_step(double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt))
    throw std::invalid_argument(
        fmt::format("rail on sleepers: time step dt = {} s must be > 0", dt));
  if (dt == dt_) return;
  dt_ = dt;
  layout_.time_step = dt;
  factorise();
  set_anchors();
}

void RailOnSleepers::read_seats(Eigen::VectorXd& z, Eigen::VectorXd& zdot) const {
  for (int j = 0; j < layout_.sleepers; ++j) {
    const granular::RigidPose& p = sleepers_[static_cast<std::size_t>(j)]->pose();
    const Eigen::Vector3d arm = p.orientation * layout_.seat_point;
    z[j] = seat_height0_[j] - (p.position + arm).z();
    zdot[j] = -(p.velocity + p.angular_velocity.cross(arm)).z();
  }
}

void RailOnSleepers::assemble_wheels(double t, Eigen::VectorXd& f) const {
  f.setZero();
  const double start = rail_start(), end = rail_end();
  const int elements = element_count();
  for (const WheelLoad& w : wheels_) {
    double x = w.position(t);
    if (!(x >= start && x <= end)) continue;  // off the rail
    x -= start;                               // from the rail's first node
    const int el = std::min(static_cast<int>(std::floor(x / element_.length)), elements - 1);
    f.segment<4>(2 * el) += element_.point_load(w.force(t), x - el * element_.length);
  }
}

void RailOnSleepers::update_seat_forces() {
  for (int j = 0; j < layout_.sleepers; ++j)
    seat_force_[j] =
        pad_.stiffness * (u_[seat_dof(j)] - z_[j]) + pad_.damping * (v_[seat_dof(j)] - zdot_[j]);
  for (int k = 0; k < end_seat_count(); ++k) {
    const Eigen::Index r = end_rail_dof(k), z = end_sleeper_dof(k);
    end_force_[k] = pad_.stiffness * (u_[r] - u_[z]) + pad_.damping * (v_[r] - v_[z]);
  }
}

void RailOnSleepers::set_anchors() {
  // The rail at each seat predicted for the end of the next DEM step (file comment, 2.).
  for (int j = 0; j < layout_.sleepers; ++j) {
    const Eigen::Index i = seat_dof(j);
    const double w = u_[i] + dt_ * v_[i] + 0.5 * dt_ * dt_ * a_[i];
    const double wdot = v_[i] + dt_ * a_[i];
    sleepers_[static_cast<std::size_t>(j)]->set_spring_dashpot_anchor(
        pad_load_[static_cast<std::size_t>(j)], seat_height0_[j] - w, -wdot);
  }
}

void RailOnSleepers::set_end_ground(double settlement, double rate) {
  if (!std::isfinite(settlement) || !std::isfinite(rate))
    throw std::invalid_argument(fmt::format(
        "rail on sleepers: the extension's ground at {} m moving at {} m/s: give finite values",
        settlement, rate));
  ground_ = settlement;
  ground_rate_ = rate;
}

void RailOnSleepers::advance() {
  const double dt = dt_, t = time_ + dt;
  const double a0 = 4.0 / (dt * dt), a1 = 2.0 / dt, a2 = 4.0 / dt;
  read_seats(z_new_, zdot_new_);
  assemble_wheels(t, f_new_);
  // Newmark, average acceleration (DESIGN.md §4.3):
  // (K + a1 C + a0 M) u_{n+1} = f_{n+1} + M (a0 u + a2 v + a) + C (a1 u + v).
  scratch_ = a0 * u_ + a2 * v_ + a_;
  rhs_.noalias() = m_ * scratch_;
  rhs_ += f_new_;
  rhs_ += weight_;
  scratch_ = a1 * u_ + v_;
  rhs_.noalias() += c_ * scratch_;
  for (int j = 0; j < layout_.sleepers; ++j)
    rhs_[seat_dof(j)] += pad_.stiffness * z_new_[j] + pad_.damping * zdot_new_[j];
  // The extension's supports on a moving ground, as the pads on their sleepers.
  const continuum::SleeperSupport& ground_support = layout_.end_support;
  if (ground_ != 0.0 || ground_rate_ != 0.0)
    for (int k = 0; k < end_seat_count(); ++k)
      rhs_[end_sleeper_dof(k)] +=
          ground_support.stiffness * ground_ + ground_support.damping * ground_rate_;
  u_new_ = solver_.solve(rhs_);
  a_new_ = a0 * (u_new_ - u_) - a2 * v_ - a_;
  v_new_ = v_ + 0.5 * dt * (a_ + a_new_);
  // The step's work and loss (rail_moving_load.hpp's bookkeeping): trapezoidal
  // wheel work, the constant weight's exact work, the pads' midpoint dissipation.
  scratch_ = u_new_ - u_;
  sums_.wheel_work += 0.5 * scratch_.dot(f_wheels_ + f_new_);
  sums_.rail_weight_work += scratch_.dot(weight_);
  if (pad_.damping > 0.0)
    for (int j = 0; j < layout_.sleepers; ++j) {
      const Eigen::Index i = seat_dof(j);
      const double rate = 0.5 * (v_[i] + v_new_[i] - zdot_[j] - zdot_new_[j]);
      sums_.pad_dissipated += dt * pad_.damping * rate * rate;
    }
  const double c_support = layout_.end_support.damping;
  for (int k = 0; k < end_seat_count(); ++k) {
    const Eigen::Index r = end_rail_dof(k), z = end_sleeper_dof(k);
    const double rate = 0.5 * (v_[r] + v_new_[r] - v_[z] - v_new_[z]);
    const double sink = 0.5 * (v_[z] + v_new_[z]) - ground_rate_;
    sums_.end_seat_dissipated += dt * (pad_.damping * rate * rate + c_support * sink * sink);
  }
  u_.swap(u_new_);
  v_.swap(v_new_);
  a_.swap(a_new_);
  f_wheels_.swap(f_new_);
  z_.swap(z_new_);
  zdot_.swap(zdot_new_);
  time_ = t;
  update_seat_forces();
  set_anchors();
}

double RailOnSleepers::rail_deflection(double x) const {
  // An end reckoned another way (rail_start() + length()) may lie a rounding
  // past it: that is the end.
  const double eps = 1e-12 * length();
  if (!(x >= rail_start() - eps && x <= rail_end() + eps))
    throw std::invalid_argument(
        fmt::format("rail on sleepers: position x = {} m lies outside the rail, [{}, {}] m", x,
                    rail_start(), rail_end()));
  const double xr = std::clamp(x - rail_start(), 0.0, length());  // from the rail's first node
  const int el = std::min(static_cast<int>(std::floor(xr / element_.length)), element_count() - 1);
  return element_.shape(xr - el * element_.length).dot(u_.segment<4>(2 * el));
}

RailEnergies RailOnSleepers::energies() const {
  RailEnergies e = sums_;
  e.rail_kinetic = 0.5 * v_.dot(m_beam_ * v_);
  e.rail_strain = 0.5 * u_.dot(k_beam_ * u_);
  e.pad_strain = 0.0;
  for (int j = 0; j < layout_.sleepers; ++j) {
    const double stretch = u_[seat_dof(j)] - z_[j];
    e.pad_strain += 0.5 * pad_.stiffness * stretch * stretch;
  }
  const continuum::SleeperSupport& support = layout_.end_support;
  e.end_seat_kinetic = e.end_seat_strain = 0.0;
  for (int k = 0; k < end_seat_count(); ++k) {
    const Eigen::Index r = end_rail_dof(k), z = end_sleeper_dof(k);
    const double stretch = u_[r] - u_[z];
    e.end_seat_kinetic += 0.5 * support.mass * v_[z] * v_[z];
    const double sink = u_[z] - ground_;
    e.end_seat_strain +=
        0.5 * pad_.stiffness * stretch * stretch + 0.5 * support.stiffness * sink * sink;
  }
  return e;
}

namespace {
constexpr std::uint64_t kStateTag = 0x7261696c736c7072ULL;  // "railslpr"
// An extended rail's state: the tag, then m after the sleepers' count (a free-ended
// rail's state keeps the first tag's bytes).
constexpr std::uint64_t kExtendedStateTag = 0x7261696c736c7078ULL;  // "railslpx"

// The energy sums in RailEnergies' order; the extension's only with one.
template <class Stream, class Io>
void sums_io(Stream& s, RailEnergies& e, bool extended, Io io) {
  for (double* x : {&e.rail_kinetic, &e.rail_strain, &e.pad_strain, &e.pad_dissipated,
                    &e.wheel_work, &e.rail_weight_work})
    io(s, *x);
  if (extended)
    for (double* x : {&e.end_seat_kinetic, &e.end_seat_strain, &e.end_seat_dissipated}) io(s, *x);
}
}  // namespace

void RailOnSleepers::save_state(std::ostream& out) const {
  const bool extended = layout_.end_seats > 0;
  core::write_raw(out, extended ? kExtendedStateTag : kStateTag);
  core::write_raw(out, static_cast<std::int64_t>(u_.size()));
  core::write_raw(out, static_cast<std::int64_t>(layout_.sleepers));
  if (extended) core::write_raw(out, static_cast<std::int64_t>(layout_.end_seats));
  core::write_raw(out, time_);
  core::write_raw(out, dt_);
  for (const Eigen::VectorXd* x : {&u_, &v_, &a_, &f_wheels_, &seat_height0_, &z_, &zdot_})
    core::write_raw_array(out, x->data(), static_cast<std::size_t>(x->size()));
  RailEnergies sums = sums_;
  sums_io(out, sums, extended, [](std::ostream& o, double& x) { core::write_raw(o, x); });
}

void RailOnSleepers::load_state(std::istream& in) {
  std::uint64_t tag = 0;
  std::int64_t dofs = 0, sleepers = 0, end_seats = 0;
  core::read_raw(in, tag);
  core::read_raw(in, dofs);
  core::read_raw(in, sleepers);
  if (tag == kExtendedStateTag) core::read_raw(in, end_seats);
  if (!in || (tag != kStateTag && tag != kExtendedStateTag))
    throw std::runtime_error("rail on sleepers: the state is truncated or not a rail's state");
  if (end_seats != layout_.end_seats)
    throw std::runtime_error(fmt::format(
        "rail on sleepers: the state was saved with end_seats = {} (the rail's extension beyond "
        "each end sleeper), this rail has end_seats = {}: build the rail with the saved run's "
        "layout",
        end_seats, layout_.end_seats));
  if (dofs != u_.size() || sleepers != layout_.sleepers)
    throw std::runtime_error(fmt::format(
        "rail on sleepers: the state holds {} rail DOFs over {} sleepers, this rail {} over {}: "
        "build the rail with the saved run's layout",
        dofs, sleepers, u_.size(), layout_.sleepers));
  double dt = 0.0;
  core::read_raw(in, time_);
  core::read_raw(in, dt);
  for (Eigen::VectorXd* x : {&u_, &v_, &a_, &f_wheels_, &seat_height0_, &z_, &zdot_})
    core::read_raw_array(in, x->data(), static_cast<std::size_t>(x->size()));
  sums_io(in, sums_, end_seats > 0, [](std::istream& i, double& x) { core::read_raw(i, x); });
  if (!in) throw std::runtime_error("rail on sleepers: truncated state");
  if (dt != dt_) {
    dt_ = dt;
    layout_.time_step = dt;
    factorise();
  }
  update_seat_forces();
  set_anchors();
}

}  // namespace trackbed::coupling
