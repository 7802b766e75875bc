// FeSurfaceBoundary's checkpoint: the saved state (TBFESB01) written and restored.
#include "trackbed/coupling/fe_surface_boundary.hpp"

#include <fmt/format.h>

#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>

namespace trackbed::coupling {
namespace {

constexpr char kStateMagic[8] = {'T', 'B', 'F', 'E', 'S', 'B', '0', '1'};

template <class T>
void put(std::ostream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}
template <class T>
void get(std::istream& in, T& v) {
  in.read(reinterpret_cast<char*>(&v), sizeof v);
}
void put_points(std::ostream& out, const std::vector<Eigen::Vector3d>& v) {
  put(out, static_cast<std::uint64_t>(v.size()));
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(Eigen::Vector3d)));
}
void get_points(std::istream& in, std::vector<Eigen::Vector3d>& v, std::size_t expected,
                const std::string& name) {
  std::uint64_t n = 0;
  get(in, n);
  if (!in || n != expected) {
    throw std::runtime_error(fmt::format(
        "FeSurfaceBoundary '{}': saved state holds {} entries where this surface has {}; "
        "restore it onto the same FE face set",
        name, n, expected));
  }
  v.resize(expected);
  in.read(reinterpret_cast<char*>(v.data()),
          static_cast<std::streamsize>(expected * sizeof(Eigen::Vector3d)));
}

}  // namespace

void FeSurfaceBoundary::save_state(std::ostream& out) const {
  out.write(kStateMagic, sizeof kStateMagic);
  put(out, static_cast<std::uint64_t>(faces_.size()));
  for (const auto* v : {&u_prev_, &u_cur_, &v_prev_, &v_cur_, &x_, &v_, &impulse_, &handed_,
                        &step_nodal_, &average_})
    put_points(out, *v);
  put(out, t_prev_);
  put(out, t_cur_);
  put(out, dt_);
  put(out, window_);
  put(out, force_impulse_);
  put(out, moment_impulse_);
  put(out, window_dem_work_);
  put(out, total_dem_work_);
  put(out, step_force_);
  put(out, step_moment_);
  put(out, stats_);
  // The warm starts as three arrays (faces, s, t): the stream of TBFESB01.
  put(out, static_cast<std::uint64_t>(warm_.size()));
  for (const WarmStart& w : warm_) put(out, w.face);
  for (const WarmStart& w : warm_) put(out, w.s);
  for (const WarmStart& w : warm_) put(out, w.t);
  const std::uint8_t valid = grid_valid_ ? 1 : 0;
  put(out, valid);
  put(out, built_reach_);
  if (grid_valid_) {
    put_points(out, built_min_);
    put_points(out, built_max_);
  }
}

void FeSurfaceBoundary::load_state(std::istream& in) {
  char magic[sizeof kStateMagic];
  in.read(magic, sizeof magic);
  if (!in || std::memcmp(magic, kStateMagic, sizeof magic) != 0) {
    throw std::runtime_error(fmt::format(
        "FeSurfaceBoundary '{}': the saved state is not an FE-surface state (bad magic); the "
        "checkpoint belongs to another model",
        options_.name));
  }
  std::uint64_t nf = 0;
  get(in, nf);
  if (nf != faces_.size()) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': saved state has {} faces, this surface {}",
                    options_.name, nf, faces_.size()));
  }
  const std::size_t n = x_.size();
  for (auto* v : {&u_prev_, &u_cur_, &v_prev_, &v_cur_, &x_, &v_, &impulse_, &handed_, &step_nodal_,
                  &average_})
    get_points(in, *v, n, options_.name);
  get(in, t_prev_);
  get(in, t_cur_);
  get(in, dt_);
  get(in, window_);
  get(in, force_impulse_);
  get(in, moment_impulse_);
  get(in, window_dem_work_);
  get(in, total_dem_work_);
  get(in, step_force_);
  get(in, step_moment_);
  FeSurfaceStats stats;
  get(in, stats);
  std::uint64_t nw = 0;
  get(in, nw);
  if (!in || nw > (std::uint64_t{1} << 32)) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': truncated saved state", options_.name));
  }
  warm_.assign(nw, WarmStart{});
  for (WarmStart& w : warm_) get(in, w.face);
  for (WarmStart& w : warm_) get(in, w.s);
  for (WarmStart& w : warm_) get(in, w.t);
  std::uint8_t valid = 0;
  get(in, valid);
  double reach = -1.0;
  get(in, reach);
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
