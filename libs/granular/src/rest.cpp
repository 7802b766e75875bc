#include "trackbed/granular/rest.hpp"

#include <fmt/format.h>

#include "trackbed/granular/material.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

namespace trackbed::granular {

bool RestMeasures::at_rest(const RestCriteria& c) const { return failures(c).empty(); }

std::string RestMeasures::failures(const RestCriteria& c) const {
  std::string out;
  auto add = [&](bool fails, const std::string& what) {
    if (!fails) return;
    out += (out.empty() ? "" : ", ") + what;
  };
  add(!(kinetic_energy_ratio < c.kinetic_energy_fraction),
      fmt::format("kinetic energy {:.3g} M g d (limit {:.3g})", kinetic_energy_ratio,
                  c.kinetic_energy_fraction));
  add(!(unbalanced_force_ratio < c.unbalanced_force_ratio),
      fmt::format("unbalanced-force ratio {:.3g} (limit {:.3g})", unbalanced_force_ratio,
                  c.unbalanced_force_ratio));
  add(!(max_speed < c.max_speed),
      fmt::format("fastest clump {:.3g} m/s (limit {:.3g}; clump {} at ({:.3f}, {:.3f}, {:.3f}) m)",
                  max_speed, c.max_speed, fastest_clump, fastest_position.x(), fastest_position.y(),
                  fastest_position.z()));
  add(!(std::abs(reaction_error()) < c.reaction_tolerance),
      fmt::format("support reaction {:.6g} N against {:.6g} N carried ({:+.3f} %, limit {:.3g} %)",
                  support_reaction, supported_load, 100.0 * reaction_error(),
                  100.0 * c.reaction_tolerance));
  return out;
}

std::string RestMeasures::describe() const {
  return fmt::format(
      "kinetic energy {:.3g} M g d, unbalanced-force ratio {:.3g}, fastest clump {:.3g} m/s "
      "(clump {} at ({:.3f}, {:.3f}, {:.3f}) m), support reaction {:.6g} N / {:.6g} N carried "
      "({:+.3f} %)",
      kinetic_energy_ratio, unbalanced_force_ratio, max_speed, fastest_clump, fastest_position.x(),
      fastest_position.y(), fastest_position.z(), support_reaction, supported_load,
      100.0 * reaction_error());
}

RestMeasures measure_rest(const Engine& e, double length_scale, std::span<const int> loading,
                          std::span<const Eigen::Vector3d> earlier_positions, double interval) {
  if (!earlier_positions.empty() &&
      (earlier_positions.size() != e.clump_count() || !(interval > 0.0))) {
    throw std::invalid_argument(fmt::format(
        "measure_rest: {} earlier positions for {} clumps over interval {} s; give one per clump "
        "and a positive interval",
        earlier_positions.size(), e.clump_count(), interval));
  }
  if (!(length_scale > 0.0)) {
    throw std::invalid_argument(
        fmt::format("measure_rest: length_scale = {} m must be positive (the mean stone diameter)",
                    length_scale));
  }
  for (int b : loading) {
    if (b < 0 || static_cast<std::size_t>(b) >= e.boundary_count()) {
      throw std::invalid_argument(fmt::format(
          "measure_rest: loading boundary {} does not exist (the engine has {} boundaries)", b,
          e.boundary_count()));
    }
  }
  RestMeasures m;
  const std::size_t nc = e.clump_count();
  if (nc == 0) return m;
  const double g = e.settings().gravity.norm();
  double mass = 0.0;
  std::vector<Eigen::Vector3d> net(nc);
  for (std::size_t c = 0; c < nc; ++c) {
    const ClumpState st = e.clump_state(static_cast<int>(c));
    mass += st.mass;
    net[c] = st.mass * e.settings().gravity;
    const double speed = earlier_positions.empty()
                             ? st.velocity.norm()
                             : (st.position - earlier_positions[c]).norm() / interval;
    if (speed > m.max_speed || m.fastest_clump < 0) {
      m.max_speed = speed;
      m.fastest_clump = static_cast<int>(c);
      m.fastest_position = st.position;
    }
  }
  const Energies en = e.energies();
  m.kinetic_energy_ratio =
      (en.kinetic_translational + en.kinetic_rotational) / (mass * g * length_scale);
  const auto clump_of = e.sphere_clumps();
  double contact_sum = 0.0;
  std::size_t contacts = 0;
  for (const ContactRecord& c : e.contacts()) {
    contact_sum += c.force.norm();
    ++contacts;
    net[static_cast<std::size_t>(clump_of[static_cast<std::size_t>(c.sphere_a)])] += c.force;
    if (c.sphere_b >= 0)
      net[static_cast<std::size_t>(clump_of[static_cast<std::size_t>(c.sphere_b)])] -= c.force;
  }
  double unbalanced = 0.0;
  for (const auto& f : net) unbalanced += f.norm();
  m.unbalanced_force_ratio = contacts > 0 ? (unbalanced / static_cast<double>(nc)) /
                                                (contact_sum / static_cast<double>(contacts))
                                          : std::numeric_limits<double>::infinity();
  m.supported_load = mass * g;
  for (std::size_t b = 0; b < e.boundary_count(); ++b) {
    const double fz = e.boundary(static_cast<int>(b)).force().z();
    if (std::find(loading.begin(), loading.end(), static_cast<int>(b)) != loading.end()) {
      m.supported_load += fz;
    } else {
      m.support_reaction -= fz;
    }
  }
  return m;
}

std::string describe_clump(const Engine& e, int clump) {
  if (clump < 0 || static_cast<std::size_t>(clump) >= e.clump_count())
    throw std::out_of_range(
        fmt::format("describe_clump: no clump {} (the engine has {})", clump, e.clump_count()));
  const ClumpState st = e.clump_state(clump);
  std::string out = fmt::format(
      "clump {} at ({:.4f}, {:.4f}, {:.4f}) m, v ({:.3g}, {:.3g}, {:.3g}) m/s, w ({:.3g}, {:.3g}, "
      "{:.3g}) rad/s",
      clump, st.position.x(), st.position.y(), st.position.z(), st.velocity.x(), st.velocity.y(),
      st.velocity.z(), st.angular_velocity.x(), st.angular_velocity.y(), st.angular_velocity.z());
  const auto owner = e.sphere_clumps();
  const auto material = e.sphere_materials();
  // A contact at 99.9 % of its Coulomb limit slides (eq. (3)'s cap).
  constexpr double kSliding = 0.999;
  int stones = 0, stones_sliding = 0;
  double stones_fn = 0.0;
  std::vector<std::string> walls;
  for (const auto& c : e.contacts()) {
    const bool a_here = owner[static_cast<std::size_t>(c.sphere_a)] == clump;
    const bool b_here = c.sphere_b >= 0 && owner[static_cast<std::size_t>(c.sphere_b)] == clump;
    if (a_here == b_here) continue;  // not this clump's, or within it
    const double fn = c.force.dot(c.normal);
    const double ft = (c.force - fn * c.normal).norm();
    const Material& ma = e.material(material[static_cast<std::size_t>(c.sphere_a)]);
    if (c.sphere_b >= 0) {
      const Material& mb = e.material(material[static_cast<std::size_t>(c.sphere_b)]);
      ++stones;
      stones_fn += fn;
      if (ft >= kSliding * pair_friction(ma, mb) * fn) ++stones_sliding;
      continue;
    }
    const Boundary& b = e.boundary(c.boundary);
    const double mu = pair_friction(ma, e.material(b.material()));
    walls.push_back(fmt::format("'{}': F_n {:.3g} N, |F_t|/F_n {:.3g} (friction {:.3g})", b.name(),
                                fn, fn > 0.0 ? ft / fn : 0.0, mu));
  }
  out += fmt::format("; {} stone contacts (F_n {:.3g} N, {} sliding)", stones, stones_fn,
                     stones_sliding);
  for (const auto& w : walls) out += "; " + w;
  return out;
}

}  // namespace trackbed::granular
