#include "trackbed/coupling/subcycling.hpp"

#include "trackbed/core/binary_io.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstring>
#include <istream>
#include <limits>
#include <ostream>
#include <stdexcept>

namespace trackbed::coupling {

TimeSteppingSubdomain::~TimeSteppingSubdomain() = default;

void TimeSteppingSubdomain::advance_steps(int n, double dt) {
  for (int k = 0; k < n; ++k) advance(dt);
}

double TimeSteppingSubdomain::mechanical_energy() const {
  return std::numeric_limits<double>::quiet_NaN();
}

SubcyclingDriver::SubcyclingDriver(TimeSteppingSubdomain& dem, TimeSteppingSubdomain& fe,
                                   FeSurfaceBoundary& interface, SubcyclingOptions options)
    : dem_(dem), fe_(fe), interface_(interface), options_(options) {
  if (options_.substeps < 0) {
    throw std::invalid_argument(
        fmt::format("SubcyclingDriver: substeps (DEM steps per FE step) must be >= 1, or 0 for the "
                    "automatic choice, got {}",
                    options_.substeps));
  }
  if (!(options_.dem_time_step > 0.0) || !std::isfinite(options_.dem_time_step)) {
    throw std::invalid_argument(
        fmt::format("SubcyclingDriver: dem_time_step must be a positive time step [s], got {}",
                    options_.dem_time_step));
  }
  if (options_.contact.known()) {
    limit_ = coupling::substep_limit(options_.contact, options_.dem_time_step, interface_.motion(),
                                     options_.energy_tolerance);
  } else if (options_.substeps == 0) {
    throw std::invalid_argument(
        "SubcyclingDriver: substeps = 0 (from the contact time) needs options.contact, the "
        "stiffest sphere-face contact (stiffest_interface_contact()); or give substeps");
  }
  if (options_.substeps == 0) {
    options_.substeps = limit_.max_substeps;
    if (options_.log)
      spdlog::info(
          "subcycling: {} DEM steps per FE step from the interface contact time t_c = {:.4g} s "
          "({:.1f} DEM steps of {:.4g} s), predicted impact energy error {:.2g} (tolerance {:.2g})",
          options_.substeps, limit_.contact_duration, limit_.steps_per_contact,
          options_.dem_time_step, limit_.energy_error, options_.energy_tolerance);
  }
  if (options_.contact.known() && options_.log) {
    if (!limit_.resolved) {
      spdlog::warn(
          "subcycling: the DEM step {:.4g} s does not resolve the interface contact (t_c = "
          "{:.4g} s, {:.1f} steps): an impact errs by {:.2g} of its energy even with one DEM "
          "step per FE step (tolerance {:.2g}); reduce the DEM time-step fraction",
          options_.dem_time_step, limit_.contact_duration, limit_.steps_per_contact,
          limit_.energy_error, options_.energy_tolerance);
    } else if (options_.substeps > limit_.max_substeps) {
      spdlog::warn(
          "subcycling: {} DEM steps per FE step cannot resolve the interface contacts: the FE "
          "step {:.4g} s is {:.2f} of the contact time t_c = {:.4g} s, an impact may err by up "
          "to {:.2g} of its energy (tolerance {:.2g}, reached up to K = {}; substeps = 0 chooses "
          "it)",
          options_.substeps, fe_time_step(), fe_time_step() / limit_.contact_duration,
          limit_.contact_duration,
          predicted_impact_energy_error(limit_.contact_duration, options_.dem_time_step,
                                        options_.substeps, interface_.motion()),
          options_.energy_tolerance, limit_.max_substeps);
    }
  }
  const double tol = 1e-9 * fe_time_step();
  if (std::abs(dem_.time() - fe_.time()) > tol ||
      std::abs(interface_.current_fe_time() - fe_.time()) > tol) {
    throw std::invalid_argument(fmt::format(
        "SubcyclingDriver: the times disagree: DEM '{}' at {} s, FE '{}' at {} s, interface "
        "FE state at {} s; start all three at the same time (FeSurfaceBoundaryOptions::"
        "initial_time)",
        dem_.name(), dem_.time(), fe_.name(), fe_.time(), interface_.current_fe_time()));
  }
  const std::size_t n = interface_.surface().node_count();
  u_before_.resize(n);
  u_after_.resize(n);
}

const CoupledStepReport& SubcyclingDriver::step() {
  CoupledStepReport report;
  auto& surface = interface_.surface();
  auto dem_window = [&] {
    const double w0 = interface_.total_dem_work();
    dem_.advance_steps(options_.substeps, options_.dem_time_step);
    report.dem_work += interface_.total_dem_work() - w0;
  };
  auto fe_step = [&] {
    const double w0 = interface_.total_dem_work();
    report.applied = interface_.hand_off_nodal_forces();
    const auto applied = interface_.applied_nodal_forces();
    surface.displacements(u_before_);
    fe_.advance(fe_time_step());
    surface.displacements(u_after_);
    for (std::size_t i = 0; i < u_after_.size(); ++i) {
      report.fe_work += applied[i].dot(u_after_[i] - u_before_[i]);
    }
    interface_.read_fe_state(fe_.time());
    report.dem_work += interface_.total_dem_work() - w0;  // Held: the jump's work
  };
  if (interface_.motion() != FaceMotion::Interpolated) {
    // DEM window [t_n, t_{n+1}] on the predicted faces, then the FE step under
    // the average force of that same window.
    dem_window();
    fe_step();
  } else {
    // FE step under the previous window's average, then the DEM window on the
    // faces interpolated between the FE states at t_n and t_{n+1}.
    fe_step();
    dem_window();
  }
  report.time = fe_.time();
  work_fe_ += report.fe_work;
  work_dem_ += report.dem_work;
  ++steps_;
  last_ = report;
  return last_;
}

namespace {
// Version 02: the step count and the latest report (01 held every step's
// report, which grew with the run).
constexpr char kDriverMagic[8] = {'T', 'B', 'S', 'U', 'B', 'C', '0', '2'};
}  // namespace

namespace {
// The report field by field (Eigen vectors are not trivially copyable).
template <class Io>
void each_value(Io&& io, CoupledStepReport& r) {
  io(r.time);
  io(r.applied.window);
  for (int k = 0; k < 3; ++k) io(r.applied.force[k]);
  for (int k = 0; k < 3; ++k) io(r.applied.moment[k]);
  io(r.applied.dem_work);
  io(r.fe_work);
  io(r.dem_work);
}
}  // namespace

void SubcyclingDriver::save(std::ostream& out) const {
  auto put = [&out](const auto& v) { core::write_raw(out, v); };
  put(kDriverMagic);
  put(work_dem_);
  put(work_fe_);
  put(steps_);
  CoupledStepReport last = last_;
  each_value(put, last);
}

void SubcyclingDriver::load(std::istream& in) {
  char magic[sizeof kDriverMagic];
  core::read_raw(in, magic);
  if (!in || std::memcmp(magic, kDriverMagic, sizeof magic) != 0) {
    throw std::runtime_error(
        "SubcyclingDriver::load: not a subcycling-driver state of this version (bad magic): the "
        "checkpoint belongs to another model or an older trackbed; rerun without --resume");
  }
  auto get = [&in](auto& v) { core::read_raw(in, v); };
  get(work_dem_);
  get(work_fe_);
  get(steps_);
  each_value(get, last_);
  if (!in || steps_ < 0) throw std::runtime_error("SubcyclingDriver::load: truncated state");
}

void SubcyclingDriver::run_until(double end) {
  const double h = fe_time_step();
  while (time() + 0.5 * h <= end) step();
}

}  // namespace trackbed::coupling
