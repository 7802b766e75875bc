// SlabEngine's checkpoint: one stream written by rank 0 from the gathered state (in
// global clump order, readable by any rank count) followed by every rank's own local
// engine (granular::Engine::save, for a bit-exact resume on the same rank count).
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <istream>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "attempt.hpp"
#include "rank_boundary.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"
#include "wire.hpp"

namespace trackbed::granular_mpi {

using granular::BoundaryContactHistory;
using granular::ClumpMotion;
using granular::PairContactHistory;

namespace {

constexpr std::uint64_t kMagic = 0x3143424c53444254ULL;  // "TBDSLBC1"
constexpr int kChunk = 1 << 30;                          // bytes per MPI call

struct Writer {
  std::string bytes;
  template <class T>
  void raw(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    raw(static_cast<std::uint64_t>(v.size()));
    if (!v.empty()) bytes.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void str(const std::string& s) {
    raw(static_cast<std::uint64_t>(s.size()));
    bytes += s;
  }
};

struct Reader {
  const std::string& bytes;
  std::size_t at = 0;
  void need(std::size_t n, const char* what) {
    if (bytes.size() - at < n)
      throw std::runtime_error(
          fmt::format("SlabEngine::load: the checkpoint is truncated in {} (at byte {} of {})",
                      what, at, bytes.size()));
  }
  template <class T>
  T raw(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, bytes.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  template <class T>
  std::vector<T> vec(const char* what) {
    const auto n = raw<std::uint64_t>(what);
    if (n > (bytes.size() - at) / sizeof(T)) need(bytes.size(), what);
    std::vector<T> v(static_cast<std::size_t>(n));
    if (n > 0) std::memcpy(v.data(), bytes.data() + at, v.size() * sizeof(T));
    at += v.size() * sizeof(T);
    return v;
  }
  std::string str(const char* what) {
    const auto n = raw<std::uint64_t>(what);
    need(static_cast<std::size_t>(n), what);
    std::string s = bytes.substr(at, static_cast<std::size_t>(n));
    at += s.size();
    return s;
  }
};

struct CentreWire {
  std::int64_t clump;
  double x[3];
};

// Rank 0's `root` gets every rank's `mine`, in rank order (empty elsewhere).
std::vector<std::string> gather_strings(MPI_Comm comm, const std::string& mine) {
  int rank = 0, ranks = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &ranks);
  if (mine.size() > static_cast<std::size_t>(kChunk) * 2)
    throw std::runtime_error(
        fmt::format("SlabEngine::save: rank {}'s engine state of {} bytes exceeds MPI's int counts",
                    rank, mine.size()));
  const int n = static_cast<int>(mine.size());
  std::vector<int> counts(static_cast<std::size_t>(ranks)), displs(static_cast<std::size_t>(ranks));
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm);
  long long total = 0;
  for (int r = 0; r < ranks; ++r) {
    displs[static_cast<std::size_t>(r)] = static_cast<int>(total);
    total += counts[static_cast<std::size_t>(r)];
  }
  if (rank == 0 && total > 2147483647LL)
    throw std::runtime_error(fmt::format(
        "SlabEngine::save: the ranks' engine states of {} bytes exceed MPI's int counts", total));
  std::string all(rank == 0 ? static_cast<std::size_t>(total) : 0, '\0');
  MPI_Gatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, 0,
              comm);
  std::vector<std::string> out;
  if (rank == 0)
    for (int r = 0; r < ranks; ++r)
      out.push_back(all.substr(static_cast<std::size_t>(displs[static_cast<std::size_t>(r)]),
                               static_cast<std::size_t>(counts[static_cast<std::size_t>(r)])));
  return out;
}

// Rank 0's `bytes` onto every rank, in chunks of kChunk.
void broadcast_string(MPI_Comm comm, std::string& bytes) {
  auto n = static_cast<std::uint64_t>(bytes.size());
  MPI_Bcast(&n, 1, MPI_UINT64_T, 0, comm);
  bytes.resize(static_cast<std::size_t>(n));
  for (std::uint64_t at = 0; at < n; at += kChunk) {
    const int len = static_cast<int>(std::min<std::uint64_t>(kChunk, n - at));
    MPI_Bcast(bytes.data() + at, len, MPI_BYTE, 0, comm);
  }
}

}  // namespace

void SlabEngine::save(std::ostream& out) const {
  check_usable("save");
  if (!local_) throw std::logic_error("SlabEngine::save: no step taken yet (nothing to save)");
  // The global state, as a migration gathers it (the authoritative histories).
  std::vector<detail::MotionWire> mw;
  std::vector<detail::PairWire> pw;
  std::vector<detail::BoundaryWire> bw;
  pack_migration(mw, pw, bw);
  std::vector<CentreWire> cw(owned_local_.size());
  for (std::size_t k = 0; k < owned_local_.size(); ++k) {
    cw[k].clump = local_ids_[static_cast<std::size_t>(owned_local_[k])];
    for (int d = 0; d < 3; ++d) cw[k].x[d] = anchor_[k][d];
  }
  auto all_mw = detail::all_gather(comm_, mw);
  auto all_pw = detail::all_gather(comm_, pw);
  auto all_bw = detail::all_gather(comm_, bw);
  const auto all_cw = detail::all_gather(comm_, cw);
  std::ostringstream mine(std::ios::binary);
  local_->save(mine);
  const auto engines = gather_strings(comm_, mine.str());
  if (rank_ != 0) return;
  // Global clump and sphere order, independent of the rank count.
  std::sort(all_mw.begin(), all_mw.end(),
            [](const auto& a, const auto& b) { return a.clump < b.clump; });
  std::sort(all_pw.begin(), all_pw.end(),
            [](const auto& a, const auto& b) { return std::tie(a.a, a.b) < std::tie(b.a, b.b); });
  std::sort(all_bw.begin(), all_bw.end(), [](const auto& a, const auto& b) {
    return std::tie(a.boundary, a.sphere, a.feature) < std::tie(b.boundary, b.sphere, b.feature);
  });
  std::vector<double> centres(3 * clumps_.size());
  for (const auto& c : all_cw)
    for (int d = 0; d < 3; ++d) centres[3 * static_cast<std::size_t>(c.clump) + d] = c.x[d];
  Writer w;
  w.raw(kMagic);
  w.raw(std::uint64_t{0});  // the length of what follows (patched below): streams can follow
  w.raw(static_cast<std::uint64_t>(ranks_));
  w.raw(static_cast<std::uint64_t>(clumps_.size()));
  w.raw(static_cast<std::uint64_t>(sphere_total_));
  w.raw(static_cast<std::uint64_t>(boundaries_.size()));
  w.raw(static_cast<std::uint64_t>(materials_.size()));
  w.raw(static_cast<std::uint64_t>(templates_.size()));
  w.raw(dt_);
  w.raw(skin_);
  w.raw(migration_skin_);
  w.raw(local_->time());
  w.raw(local_->step_count());
  w.raw(migrations_);
  w.raw(moved_);
  w.raw(static_cast<std::int32_t>(partition_->axis()));
  w.raw(partition_->halo());
  w.vec(partition_->cuts());
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    for (int d = 0; d < 3; ++d) w.raw(reactions_->force[b][d]);
    for (int d = 0; d < 3; ++d) w.raw(reactions_->moment[b][d]);
  }
  w.vec(all_mw);
  w.vec(all_pw);
  w.vec(all_bw);
  for (const auto* b : reactions_->inner) {
    std::ostringstream os(std::ios::binary);
    b->save_state(os);
    w.str(os.str());
  }
  // The decomposition and the ranks' engines (the bit-exact resume).
  w.vec(owner_);
  w.vec(centres);
  for (const auto& e : engines) w.str(e);
  const auto length = static_cast<std::uint64_t>(w.bytes.size() - 2 * sizeof(std::uint64_t));
  std::memcpy(w.bytes.data() + sizeof(std::uint64_t), &length, sizeof(length));
  out.write(w.bytes.data(), static_cast<std::streamsize>(w.bytes.size()));
  if (!out) throw std::runtime_error("SlabEngine::save: writing the checkpoint failed");
}

void SlabEngine::load(std::istream& in) {
  check_usable("load");
  std::string bytes;
  if (rank_ == 0) {
    // The header (magic, length), then exactly the checkpoint: what follows it in the
    // stream is left there (a coupled model's state, the FE's).
    std::uint64_t head[2] = {0, 0};
    in.read(reinterpret_cast<char*>(head), sizeof(head));
    bytes.assign(reinterpret_cast<const char*>(head), static_cast<std::size_t>(in.gcount()));
    if (in && head[0] == kMagic && head[1] < (std::uint64_t{1} << 40)) {
      std::string body(static_cast<std::size_t>(head[1]), '\0');
      in.read(body.data(), static_cast<std::streamsize>(body.size()));
      body.resize(static_cast<std::size_t>(in.gcount()));
      bytes += body;
    }
  }
  broadcast_string(comm_, bytes);
  // Every rank parses the same bytes (the same refusals on every rank); the local
  // engines' loads are agreed on.
  load_checkpoint(bytes);
}

void SlabEngine::load_checkpoint(const std::string& bytes) {
  Reader r{bytes};
  if (bytes.empty() || r.raw<std::uint64_t>("its header") != kMagic)
    throw std::runtime_error(
        "SlabEngine::load: not a SlabEngine checkpoint (bad magic; write it with "
        "SlabEngine::save)");
  const auto length = r.raw<std::uint64_t>("its header");
  if (bytes.size() - r.at != length)
    throw std::runtime_error(
        fmt::format("SlabEngine::load: the checkpoint is truncated ({} of its {} bytes)",
                    bytes.size() - r.at, length));
  const auto saved_ranks = r.raw<std::uint64_t>("its header");
  const auto check = [](const char* what, std::uint64_t file, std::size_t here) {
    if (file != here)
      throw std::runtime_error(fmt::format(
          "SlabEngine::load: the checkpoint has {} {}, this engine {}; set the engine up as the "
          "one that saved it",
          file, what, here));
  };
  check("clumps", r.raw<std::uint64_t>("its header"), clumps_.size());
  check("spheres", r.raw<std::uint64_t>("its header"), static_cast<std::size_t>(sphere_total_));
  check("boundaries", r.raw<std::uint64_t>("its header"), boundaries_.size());
  check("materials", r.raw<std::uint64_t>("its header"), materials_.size());
  check("templates", r.raw<std::uint64_t>("its header"), templates_.size());
  const auto dt = r.raw<double>("its header");
  const auto skin = r.raw<double>("its header");
  const auto migration_skin = r.raw<double>("its header");
  const auto time = r.raw<double>("its header");
  const auto step = r.raw<std::int64_t>("its header");
  const auto migrations = r.raw<std::int64_t>("its header");
  const auto moved = r.raw<std::int64_t>("its header");
  const auto axis = r.raw<std::int32_t>("its header");
  const auto halo = r.raw<double>("its header");
  auto cuts = r.vec<double>("the cuts");
  const auto nb = boundaries_.size();
  std::vector<Eigen::Vector3d> force(nb), moment(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    for (int d = 0; d < 3; ++d) force[b][d] = r.raw<double>("the reactions");
    for (int d = 0; d < 3; ++d) moment[b][d] = r.raw<double>("the reactions");
  }
  const auto all_mw = r.vec<detail::MotionWire>("the clump states");
  const auto all_pw = r.vec<detail::PairWire>("the pair histories");
  const auto all_bw = r.vec<detail::BoundaryWire>("the boundary contacts");
  check("clump states", all_mw.size(), clumps_.size());
  std::vector<std::string> states(nb);
  for (auto& s : states) s = r.str("the boundary states");
  const auto owners = r.vec<int>("the owners");
  const auto centres_raw = r.vec<double>("the centres");
  check("owners", owners.size(), clumps_.size());
  check("centres (x 3)", centres_raw.size(), 3 * clumps_.size());
  const bool exact = saved_ranks == static_cast<std::uint64_t>(ranks_);
  std::string engine;
  for (std::uint64_t q = 0; q < saved_ranks; ++q) {
    std::string e = r.str("the ranks' engines");
    if (exact && q == static_cast<std::uint64_t>(rank_)) engine = std::move(e);
  }
  // The resolved steps of the saving engine (the same settings resolve the same).
  dt_ = dt;
  skin_ = skin;
  migration_skin_ = migration_skin;
  settings_.time_step = dt_;
  settings_.skin = skin_;
  prepared_ = true;
  const std::pair<double, std::int64_t> clock{time, step};
  if (exact) {
    // The decomposition as saved: ownership and ghosts from the centres at the last
    // migration, then each rank's engine exactly (its neighbour lists, histories,
    // energies and boundary states included).
    partition_ = std::make_unique<SlabPartition>(axis, std::move(cuts), halo);
    std::vector<Eigen::Vector3d> centres(clumps_.size());
    for (std::size_t g = 0; g < centres.size(); ++g)
      centres[g] =
          Eigen::Vector3d(centres_raw[3 * g], centres_raw[3 * g + 1], centres_raw[3 * g + 2]);
    std::vector<ClumpMotion> motion(clumps_.size());
    for (const auto& w : all_mw)
      motion[static_cast<std::size_t>(w.clump)] = detail::unpack_motion(w.d);
    owner_.assign(clumps_.size(), -1);
    agree(detail::attempt([&] {
            build_local(&motion, {}, {}, &centres, &clock);
            if (!std::equal(owner_.begin(), owner_.end(), owners.begin()))
              throw std::runtime_error(
                  "SlabEngine::load: the checkpoint's owners do not follow from its cuts and "
                  "centres (a corrupt checkpoint)");
            std::istringstream es(engine, std::ios::binary);
            local_->load(es);
          }),
          "loading its engine from the checkpoint");
    migrations_ = migrations;
    moved_ = moved;
  } else {
    // Another rank count: cut anew and rebuild from the global state, as a migration.
    for (std::size_t b = 0; b < nb; ++b) {
      std::istringstream bs(states[b], std::ios::binary);
      reactions_->inner[b]->load_state(bs);
    }
    if (slab_settings_.cuts.empty()) {
      std::vector<Eigen::Vector3d> x;
      x.reserve(all_mw.size());
      for (const auto& w : all_mw) x.emplace_back(w.d[0], w.d[1], w.d[2]);
      partition_ = std::make_unique<SlabPartition>(SlabPartition::by_counts(axis, ranks_, x, halo));
    } else {
      if (slab_settings_.cuts.size() != static_cast<std::size_t>(ranks_) - 1)
        throw std::invalid_argument(fmt::format(
            "SlabSettings: {} cuts given for {} ranks; give ranks - 1 = {} (or none: placed by "
            "counts)",
            slab_settings_.cuts.size(), ranks_, ranks_ - 1));
      partition_ = std::make_unique<SlabPartition>(axis, slab_settings_.cuts, halo);
    }
    std::vector<detail::MotionWire> mw = all_mw;
    owner_.assign(clumps_.size(), -1);
    migrations_ = migrations;
    moved_ = moved;
    local_.reset();
    agree(detail::attempt([&] { unpack_migration(mw, all_pw, all_bw, &clock); }),
          "rebuilding its engine from the checkpoint");
  }
  reactions_->force = force;
  reactions_->moment = moment;
}

}  // namespace trackbed::granular_mpi
