// FeSurfaceBoundary's checkpoint: the saved state (TBFESB01) written and restored.
#include "trackbed/coupling/fe_surface_boundary.hpp"

#include "trackbed/core/binary_io.hpp"

#include <fmt/format.h>

#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>

namespace trackbed::coupling {
namespace {

constexpr char kStateMagic[8] = {'T', 'B', 'F', 'E', 'S', 'B', '0', '1'};

using core::read_raw;
using core::write_counted;
using core::write_raw;

void get_points(std::istream& in, std::vector<Eigen::Vector3d>& v, std::size_t expected,
                const std::string& name) {
  std::uint64_t n = 0;
  read_raw(in, n);
  if (!in || n != expected) {
    throw std::runtime_error(fmt::format(
        "FeSurfaceBoundary '{}': saved state holds {} entries where this surface has {}; "
        "restore it onto the same FE face set",
        name, n, expected));
  }
  v.resize(expected);
  core::read_raw_array(in, v.data(), v.size());
}

}  // namespace

void FeSurfaceBoundary::save_state(std::ostream& out) const {
  write_raw(out, kStateMagic);
  write_raw(out, static_cast<std::uint64_t>(faces_.size()));
  for (const auto* v : {&u_prev_, &u_cur_, &v_prev_, &v_cur_, &x_, &v_, &impulse_, &handed_,
                        &step_nodal_, &average_})
    write_counted(out, *v);
  write_raw(out, t_prev_);
  write_raw(out, t_cur_);
  write_raw(out, dt_);
  write_raw(out, window_);
  write_raw(out, force_impulse_);
  write_raw(out, moment_impulse_);
  write_raw(out, window_dem_work_);
  write_raw(out, total_dem_work_);
  write_raw(out, step_force_);
  write_raw(out, step_moment_);
  write_raw(out, stats_);
  // The warm starts as three arrays (faces, s, t): the stream of TBFESB01.
  write_raw(out, static_cast<std::uint64_t>(warm_.size()));
  for (const WarmStart& w : warm_) write_raw(out, w.face);
  for (const WarmStart& w : warm_) write_raw(out, w.s);
  for (const WarmStart& w : warm_) write_raw(out, w.t);
  const std::uint8_t valid = grid_valid_ ? 1 : 0;
  write_raw(out, valid);
  write_raw(out, built_reach_);
  if (grid_valid_) {
    write_counted(out, built_min_);
    write_counted(out, built_max_);
  }
}

void FeSurfaceBoundary::renumber_spheres(std::span<const std::int32_t> old_index) {
  std::vector<WarmStart> moved(old_index.size());
  for (std::size_t i = 0; i < old_index.size(); ++i) {
    const std::int32_t o = old_index[i];
    if (o >= 0 && static_cast<std::size_t>(o) < warm_.size())
      moved[i] = warm_[static_cast<std::size_t>(o)];
  }
  warm_ = std::move(moved);
}

void FeSurfaceBoundary::load_state(std::istream& in) {
  char magic[sizeof kStateMagic];
  read_raw(in, magic);
  if (!in || std::memcmp(magic, kStateMagic, sizeof magic) != 0) {
    throw std::runtime_error(fmt::format(
        "FeSurfaceBoundary '{}': the saved state is not an FE-surface state (bad magic); the "
        "checkpoint belongs to another model",
        options_.name));
  }
  std::uint64_t nf = 0;
  read_raw(in, nf);
  if (nf != faces_.size()) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': saved state has {} faces, this surface {}",
                    options_.name, nf, faces_.size()));
  }
  const std::size_t n = x_.size();
  for (auto* v : {&u_prev_, &u_cur_, &v_prev_, &v_cur_, &x_, &v_, &impulse_, &handed_, &step_nodal_,
                  &average_})
    get_points(in, *v, n, options_.name);
  read_raw(in, t_prev_);
  read_raw(in, t_cur_);
  read_raw(in, dt_);
  read_raw(in, window_);
  read_raw(in, force_impulse_);
  read_raw(in, moment_impulse_);
  read_raw(in, window_dem_work_);
  read_raw(in, total_dem_work_);
  read_raw(in, step_force_);
  read_raw(in, step_moment_);
  FeSurfaceStats stats;
  read_raw(in, stats);
  std::uint64_t nw = 0;
  read_raw(in, nw);
  if (!in || nw > (std::uint64_t{1} << 32)) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': truncated saved state", options_.name));
  }
  warm_.assign(nw, WarmStart{});
  for (WarmStart& w : warm_) read_raw(in, w.face);
  for (WarmStart& w : warm_) read_raw(in, w.s);
  for (WarmStart& w : warm_) read_raw(in, w.t);
  std::uint8_t valid = 0;
  read_raw(in, valid);
  double reach = -1.0;
  read_raw(in, reach);
  grid_valid_ = false;
  if (valid != 0) {
    // Rebuild the grid as it was built (same boxes, same reach), so that the
    // rebuild decisions of the continuation are those of the uninterrupted run.
    get_points(in, box_min_, faces_.size(), options_.name);
    get_points(in, box_max_, faces_.size(), options_.name);
    rebuild_grid(reach);
  }
  if (!in) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': truncated saved state", options_.name));
  }
  update_face_boxes();  // the boxes of the restored geometry x_
  held_geometry_ = false;
  stats_ = stats;
  near_epoch_ = 0;  // the candidate list is rebuilt at the next find_contacts
  // The restored FE state already carries the last hand-off's forces.
  surface_.restore_nodal_forces(handed_);
}

}  // namespace trackbed::coupling
