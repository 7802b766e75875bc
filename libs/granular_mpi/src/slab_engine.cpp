// SlabEngine: replicated setup, resolution of the time step and skin as a serial engine
// would, the local engine's (re)build and migration.
#include "trackbed/granular_mpi/slab_engine.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "attempt.hpp"
#include "rank_boundary.hpp"
#include "wire.hpp"

namespace trackbed::granular_mpi {

using granular::BoundaryContactHistory;
using granular::ClumpInit;
using granular::ClumpMotion;
using granular::PairContactHistory;

SlabEngine::SlabEngine(MPI_Comm comm, granular::EngineSettings settings, SlabSettings slabs)
    : settings_(std::move(settings)), slab_settings_(std::move(slabs)) {
  MPI_Comm_dup(comm, &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &ranks_);
  reactions_ = std::make_unique<detail::BoundaryReactions>();
  reactions_->comm = comm_;
  reactions_->ranks = ranks_;
  if (settings_.periodic.any())
    throw std::invalid_argument(
        "SlabEngine: EngineSettings.periodic is not supported yet (a periodic cut axis needs "
        "wrapped ghosts); use walls, or the serial granular::Engine");
  // Validated as a serial engine validates them (throws the same messages).
  granular::Engine check(settings_);
  (void)check;
}

SlabEngine::~SlabEngine() {
  if (comm_ != MPI_COMM_NULL) MPI_Comm_free(&comm_);
}

int SlabEngine::add_material(const granular::Material& material) {
  material.validate();
  materials_.push_back(material);
  return static_cast<int>(materials_.size()) - 1;
}

int SlabEngine::add_template(const granular::ClumpTemplate& t) {
  // Validated against the materials by a throwaway engine (the serial messages).
  granular::Engine check(settings_);
  for (const auto& m : materials_) check.add_material(m);
  check.add_template(t);
  templates_.push_back(t);
  return static_cast<int>(templates_.size()) - 1;
}

int SlabEngine::add_clump(int template_id, const ClumpInit& init) {
  if (prepared_)
    throw std::logic_error("SlabEngine::add_clump: clumps must be added before the first step");
  if (template_id < 0 || template_id >= static_cast<int>(templates_.size()))
    throw std::invalid_argument(
        fmt::format("SlabEngine::add_clump: template {} does not exist ({} templates)", template_id,
                    templates_.size()));
  if (!init.position.allFinite() || !init.velocity.allFinite() ||
      !init.angular_velocity.allFinite())
    throw std::invalid_argument("SlabEngine::add_clump: position and velocities must be finite");
  clumps_.push_back({template_id, init, false, sphere_total_});
  sphere_total_ +=
      static_cast<std::int64_t>(templates_[static_cast<std::size_t>(template_id)].size());
  return static_cast<int>(clumps_.size()) - 1;
}

int SlabEngine::add_boundary(std::shared_ptr<granular::Boundary> boundary) {
  if (prepared_)
    throw std::logic_error(
        "SlabEngine::add_boundary: boundaries must be added before the first step");
  if (!boundary) throw std::invalid_argument("SlabEngine::add_boundary: null boundary");
  auto& r = *reactions_;
  r.inner.push_back(boundary.get());
  r.walls.push_back(dynamic_cast<granular::Wall*>(boundary.get()));
  r.force.emplace_back(Eigen::Vector3d::Zero());
  r.moment.emplace_back(Eigen::Vector3d::Zero());
  boundaries_.push_back(
      std::make_shared<detail::RankBoundary>(std::move(boundary), r, boundaries_.size()));
  return static_cast<int>(boundaries_.size()) - 1;
}

namespace {
void check_boundary(int boundary, std::size_t count, const char* caller) {
  if (boundary < 0 || static_cast<std::size_t>(boundary) >= count)
    throw std::invalid_argument(fmt::format("SlabEngine::{}: boundary {} does not exist ({} added)",
                                            caller, boundary, count));
}
}  // namespace

granular::Boundary& SlabEngine::boundary(int boundary) const {
  check_boundary(boundary, boundaries_.size(), "boundary");
  return *reactions_->inner[static_cast<std::size_t>(boundary)];
}

Eigen::Vector3d SlabEngine::boundary_force(int boundary) const {
  check_boundary(boundary, boundaries_.size(), "boundary_force");
  return reactions_->force[static_cast<std::size_t>(boundary)];
}

Eigen::Vector3d SlabEngine::boundary_moment(int boundary) const {
  check_boundary(boundary, boundaries_.size(), "boundary_moment");
  return reactions_->moment[static_cast<std::size_t>(boundary)];
}

void SlabEngine::set_fixed(int clump, bool fixed) {
  if (prepared_) throw std::logic_error("SlabEngine::set_fixed: set before the first step");
  if (clump < 0 || static_cast<std::size_t>(clump) >= clumps_.size())
    throw std::invalid_argument(fmt::format(
        "SlabEngine::set_fixed: clump {} does not exist ({} clumps)", clump, clumps_.size()));
  clumps_[static_cast<std::size_t>(clump)].fixed = fixed;
}

double SlabEngine::time() const { return local_ ? local_->time() : 0.0; }

const SlabPartition& SlabEngine::partition() const {
  if (!partition_) throw std::logic_error("SlabEngine::partition: no step taken yet");
  return *partition_;
}

void SlabEngine::prepare() {
  if (prepared_) return;
  if (clumps_.empty()) throw std::logic_error("SlabEngine: add clumps before stepping");
  if (sphere_total_ > 2147483647)
    throw std::invalid_argument(fmt::format(
        "SlabEngine: {} spheres exceed the 2^31 - 1 of the engine's int32 sphere indices",
        sphere_total_));
  // The time step and the skin exactly as a serial engine with all the clumps would
  // resolve them (Engine::prepare): the estimate's minimum radius per material is
  // that of the templates in use, the skin 0.1 x the mean diameter in sphere order.
  std::vector<std::uint8_t> used(templates_.size(), 0);
  for (const auto& c : clumps_) used[static_cast<std::size_t>(c.template_id)] = 1;
  dt_ = settings_.time_step;
  if (!(dt_ > 0.0)) {
    granular::Engine probe(settings_);
    for (const auto& m : materials_) probe.add_material(m);
    for (std::size_t t = 0; t < templates_.size(); ++t) {
      probe.add_template(templates_[t]);
      if (used[t]) probe.add_clump(static_cast<int>(t), {});
    }
    dt_ = probe.estimate_time_step();
  }
  skin_ = settings_.skin;
  if (!(skin_ > 0.0)) {
    double sum = 0.0;
    for (const auto& c : clumps_)
      for (double r : templates_[static_cast<std::size_t>(c.template_id)].radii) sum += r;
    skin_ = 0.1 * 2.0 * sum / static_cast<double>(sphere_total_);
  }
  double rmax = 0.0;
  for (std::size_t t = 0; t < templates_.size(); ++t) {
    if (!used[t]) continue;
    const auto& tp = templates_[t];
    for (std::size_t k = 0; k < tp.size(); ++k)
      rmax = std::max(rmax, tp.positions[k].norm() + tp.radii[k]);
  }
  if (!(slab_settings_.migration_skin >= 0.0 && std::isfinite(slab_settings_.migration_skin)))
    throw std::invalid_argument(fmt::format(
        "SlabSettings: migration_skin = {} m must be finite and >= 0 (0 = the neighbour skin)",
        slab_settings_.migration_skin));
  migration_skin_ = slab_settings_.migration_skin > 0.0 ? slab_settings_.migration_skin : skin_;
  const double halo = 2.0 * rmax + migration_skin_;
  const int axis = slab_settings_.axis;
  if (slab_settings_.cuts.empty()) {
    std::vector<Eigen::Vector3d> centres;
    centres.reserve(clumps_.size());
    for (const auto& c : clumps_) centres.push_back(c.init.position);
    partition_ =
        std::make_unique<SlabPartition>(SlabPartition::by_counts(axis, ranks_, centres, halo));
  } else {
    if (slab_settings_.cuts.size() != static_cast<std::size_t>(ranks_) - 1)
      throw std::invalid_argument(
          fmt::format("SlabSettings: {} cuts given for {} ranks; give ranks - 1 = {} (or none: "
                      "placed by counts)",
                      slab_settings_.cuts.size(), ranks_, ranks_ - 1));
    partition_ = std::make_unique<SlabPartition>(axis, slab_settings_.cuts, halo);
  }
  settings_.time_step = dt_;
  settings_.skin = skin_;
  owner_.assign(clumps_.size(), -1);
  prepared_ = true;
  // The first build (a rank may refuse, e.g. a boundary): agreed on as a migration's.
  agree(detail::attempt([&] { build_local(nullptr, {}, {}); }), "building its first engine");
}

void SlabEngine::build_local(const std::vector<ClumpMotion>* motion,
                             std::span<const PairContactHistory> pairs,
                             std::span<const BoundaryContactHistory> bnd,
                             const std::vector<Eigen::Vector3d>* centres,
                             const std::pair<double, std::int64_t>* clock) {
  const double t_now = clock ? clock->first : local_ ? local_->time() : 0.0;
  const std::int64_t s_now = clock ? clock->second : local_ ? local_->step_count() : 0;
  const auto n = clumps_.size();
  // Ownership and ghosts follow `centres` where given (a checkpoint's centres at its
  // last migration), else the states' (or the initial) centres.
  auto centre = [&](std::size_t g) {
    return centres ? (*centres)[g] : motion ? (*motion)[g].position : clumps_[g].init.position;
  };
  std::int64_t moved = 0;
  local_ids_.clear();
  for (std::size_t g = 0; g < n; ++g) {
    const Eigen::Vector3d x = centre(g);
    const int o = partition_->slab_of(x);
    if (owner_[g] >= 0 && owner_[g] != o) ++moved;
    owner_[g] = o;
    if (o == rank_ || partition_->in_halo_of(rank_, x))
      local_ids_.push_back(static_cast<std::int32_t>(g));
  }
  if (migrations_ > 0) moved_ += moved;
  ++migrations_;
  auto eng = std::make_unique<granular::Engine>(settings_);
  for (const auto& m : materials_) eng->add_material(m);
  for (const auto& t : templates_) eng->add_template(t);
  // The previous engine's numbering, for the boundaries' per-sphere state.
  const bool renumber = local_ != nullptr;
  std::vector<std::int64_t> before;
  if (renumber) before.swap(local_sphere_global_);
  local_sphere_global_.clear();
  std::vector<std::uint8_t>& owned_sphere = reactions_->owned;  // the boundary views read it
  owned_sphere.clear();
  owned_local_.clear();
  anchor_.clear();
  send_.assign(static_cast<std::size_t>(ranks_), {});
  recv_.assign(static_cast<std::size_t>(ranks_), {});
  for (std::size_t l = 0; l < local_ids_.size(); ++l) {
    const auto g = static_cast<std::size_t>(local_ids_[l]);
    const auto& rec = clumps_[g];
    ClumpInit init = rec.init;
    if (motion) {
      const ClumpMotion& s = (*motion)[g];
      init = {s.position, s.orientation, s.velocity, s.angular_velocity};
    }
    const int c = eng->add_clump(rec.template_id, init);
    if (rec.fixed) eng->set_fixed(c, true);
    // The exact state (add_clump normalises the orientation and derives the angular
    // momentum again, which can change their last bits).
    if (motion) eng->set_clump_motion(c, (*motion)[g]);
    const auto ns = templates_[static_cast<std::size_t>(rec.template_id)].size();
    for (std::size_t k = 0; k < ns; ++k) {
      local_sphere_global_.push_back(rec.first_sphere + static_cast<std::int64_t>(k));
      owned_sphere.push_back(owner_[g] == rank_ ? 1 : 0);
    }
    const auto li = static_cast<std::int32_t>(l);
    const Eigen::Vector3d x = centre(g);
    if (owner_[g] == rank_) {
      owned_local_.push_back(li);
      anchor_.push_back(x);
      for (int q = 0; q < ranks_; ++q)
        if (q != rank_ && partition_->in_halo_of(q, x))
          send_[static_cast<std::size_t>(q)].push_back(li);
    } else {
      recv_[static_cast<std::size_t>(owner_[g])].push_back(li);
    }
  }
  for (const auto& b : boundaries_) eng->add_boundary(b);
  if (renumber) {
    // Both numberings ascend in the global one: merge them.
    std::vector<std::int32_t> old_index(local_sphere_global_.size(), -1);
    std::size_t j = 0;
    for (std::size_t i = 0; i < old_index.size(); ++i) {
      while (j < before.size() && before[j] < local_sphere_global_[i]) ++j;
      if (j < before.size() && before[j] == local_sphere_global_[i])
        old_index[i] = static_cast<std::int32_t>(j);
    }
    for (const auto& b : boundaries_) b->renumber_spheres(old_index);
  }
  eng->set_clock(t_now, s_now);
  // The histories in local numbering: local spheres are ascending in global numbering.
  auto local_sphere = [&](std::int64_t gs) -> std::int32_t {
    const auto it = std::lower_bound(local_sphere_global_.begin(), local_sphere_global_.end(), gs);
    if (it == local_sphere_global_.end() || *it != gs) return -1;
    return static_cast<std::int32_t>(it - local_sphere_global_.begin());
  };
  std::vector<PairContactHistory> lp;
  for (const auto& p : pairs) {
    const std::int32_t a = local_sphere(p.sphere_a), b = local_sphere(p.sphere_b);
    if (a < 0 || b < 0) continue;
    lp.push_back({a, b, p.history, p.force});
  }
  std::vector<BoundaryContactHistory> lb;
  for (const auto& h : bnd) {
    const std::int32_t s = local_sphere(h.contact.sphere);
    if (s < 0) continue;
    lb.push_back(h);
    lb.back().contact.sphere = s;
  }
  eng->set_contact_histories(lp, lb);
  local_ = std::move(eng);
  send_buf_.resize(static_cast<std::size_t>(ranks_));
  recv_buf_.resize(static_cast<std::size_t>(ranks_));
}

void SlabEngine::migrate() {
  check_usable("migrate");
  if (!prepared_) {
    prepare();
    return;
  }
  const std::string phase = fmt::format("in the migration after step {}", local_->step_count());
  // The authoritative histories: a pair's from the owner of its lower sphere's clump, a
  // boundary contact's from the owner of its sphere's clump (complete there: every
  // partner of an owned clump is local). Each rank's local work is agreed on before the
  // gathers and after the rebuild, so that a rank that throws leaves none waiting.
  std::vector<detail::MotionWire> mw;
  std::vector<detail::PairWire> pw;
  std::vector<detail::BoundaryWire> bw;
  agree(detail::attempt([&] { pack_migration(mw, pw, bw); }), phase + " (packing its state)");
  const auto all_mw = detail::all_gather(comm_, mw);
  const auto all_pw = detail::all_gather(comm_, pw);
  const auto all_bw = detail::all_gather(comm_, bw);
  agree(detail::attempt([&] { unpack_migration(all_mw, all_pw, all_bw); }),
        phase + " (rebuilding its engine)");
}

void SlabEngine::pack_migration(std::vector<detail::MotionWire>& mw,
                                std::vector<detail::PairWire>& pw,
                                std::vector<detail::BoundaryWire>& bw) const {
  mw = owned_motion();
  const auto sphere_clump = local_->sphere_clumps();
  auto owned = [&](std::int32_t s) {
    return owner_[static_cast<std::size_t>(
               local_ids_[static_cast<std::size_t>(sphere_clump[static_cast<std::size_t>(s)])])] ==
           rank_;
  };
  for (const auto& p : local_->pair_histories()) {
    if (!owned(p.sphere_a)) continue;
    pw.push_back({local_sphere_global_[static_cast<std::size_t>(p.sphere_a)],
                  local_sphere_global_[static_cast<std::size_t>(p.sphere_b)],
                  detail::pack_history(p.history),
                  {p.force.x(), p.force.y(), p.force.z()}});
  }
  for (const auto& h : local_->boundary_histories()) {
    if (!owned(h.contact.sphere)) continue;
    const auto& c = h.contact;
    bw.push_back({local_sphere_global_[static_cast<std::size_t>(c.sphere)],
                  c.feature,
                  h.boundary,
                  {c.point.x(), c.point.y(), c.point.z()},
                  {c.normal.x(), c.normal.y(), c.normal.z()},
                  {c.velocity.x(), c.velocity.y(), c.velocity.z()},
                  c.gap,
                  detail::pack_history(h.history),
                  {h.force_on_boundary.x(), h.force_on_boundary.y(), h.force_on_boundary.z()}});
  }
}

void SlabEngine::unpack_migration(const std::vector<detail::MotionWire>& all_mw,
                                  const std::vector<detail::PairWire>& all_pw,
                                  const std::vector<detail::BoundaryWire>& all_bw,
                                  const std::pair<double, std::int64_t>* clock) {
  if (all_mw.size() != clumps_.size())
    throw std::logic_error("SlabEngine::migrate: the ranks own a wrong number of clumps");
  std::vector<ClumpMotion> motion(clumps_.size());
  for (const auto& w : all_mw)
    motion[static_cast<std::size_t>(w.clump)] = detail::unpack_motion(w.d);
  // Global sphere numbers fit the records' int32 fields (prepare() checks the total).
  std::vector<PairContactHistory> pairs;
  pairs.reserve(all_pw.size());
  for (const auto& w : all_pw)
    pairs.push_back({static_cast<std::int32_t>(w.a), static_cast<std::int32_t>(w.b),
                     detail::unpack_history(w.h),
                     Eigen::Vector3d(w.force[0], w.force[1], w.force[2])});
  std::vector<BoundaryContactHistory> bnd;
  bnd.reserve(all_bw.size());
  for (const auto& w : all_bw) {
    BoundaryContactHistory h;
    h.boundary = static_cast<std::int32_t>(w.boundary);
    h.contact.sphere = static_cast<std::int32_t>(w.sphere);
    h.contact.feature = w.feature;
    h.contact.point = Eigen::Vector3d(w.point[0], w.point[1], w.point[2]);
    h.contact.normal = Eigen::Vector3d(w.normal[0], w.normal[1], w.normal[2]);
    h.contact.velocity = Eigen::Vector3d(w.velocity[0], w.velocity[1], w.velocity[2]);
    h.contact.gap = w.gap;
    h.history = detail::unpack_history(w.h);
    h.force_on_boundary =
        Eigen::Vector3d(w.force_on_boundary[0], w.force_on_boundary[1], w.force_on_boundary[2]);
    bnd.push_back(h);
  }
  build_local(&motion, pairs, bnd, nullptr, clock);
}

}  // namespace trackbed::granular_mpi
