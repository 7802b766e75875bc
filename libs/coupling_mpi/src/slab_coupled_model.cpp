// SlabCoupledModel: the DEM side over the SlabEngine, the FE side on rank 0 with its
// time broadcast, the derived material, and the report summed over the ranks.
#include "trackbed/coupling_mpi/slab_coupled_model.hpp"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <cstring>
#include <istream>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "trackbed/coupling/substep_limit.hpp"

namespace trackbed::coupling_mpi {

/// The SlabEngine as the DEM side: n steps of its own time step.
class SlabCoupledModel::DemSide final : public coupling::TimeSteppingSubdomain {
 public:
  explicit DemSide(granular_mpi::SlabEngine& engine) : engine_(engine) {}
  [[nodiscard]] std::string name() const override { return "granular_mpi"; }
  [[nodiscard]] double time() const override { return engine_.time(); }
  void advance(double dt) override { advance_steps(1, dt); }
  void advance_steps(int n, double dt) override {
    if (dt != engine_.time_step())
      throw std::invalid_argument(fmt::format(
          "SlabCoupledModel: the driver asks for DEM steps of {} s, the engine takes {} s "
          "(a SlabEngine's step is fixed at its first step: set EngineSettings::time_step)",
          dt, engine_.time_step()));
    engine_.step(n);
  }

 private:
  granular_mpi::SlabEngine& engine_;
};

/// The FE on rank 0: it steps there; its time (or its failure) is broadcast, so every
/// rank's driver sees the same time and none waits for a rank 0 that threw.
class SlabCoupledModel::FeSide final : public coupling::TimeSteppingSubdomain {
 public:
  FeSide(MPI_Comm comm, int rank, coupling::TimeSteppingSubdomain* fe, double time)
      : comm_(comm), rank_(rank), fe_(fe), time_(time) {}
  [[nodiscard]] std::string name() const override { return fe_ ? fe_->name() : "fe_on_rank_0"; }
  [[nodiscard]] double time() const override { return time_; }
  // A restored run's FE time (rank 0's, from the checkpoint).
  void set_time(double t) { time_ = t; }
  void advance(double dt) override {
    std::string error;
    if (rank_ == 0) {
      try {
        fe_->advance(dt);
        time_ = fe_->time();
      } catch (const std::exception& e) {
        error = e.what();
        if (error.empty()) error = "(no message)";
      }
    }
    // Rank 0's time and the length of its error message (0: none), then the message.
    std::array<double, 2> head{time_, static_cast<double>(error.size())};
    MPI_Bcast(head.data(), 2, MPI_DOUBLE, 0, comm_);
    time_ = head[0];
    if (head[1] == 0.0) return;
    error.resize(static_cast<std::size_t>(head[1]));
    MPI_Bcast(error.data(), static_cast<int>(error.size()), MPI_CHAR, 0, comm_);
    throw granular_mpi::RankFailure(
        0, fmt::format("SlabCoupledModel: the FE step to t = {} s failed on rank 0: {} (every "
                       "rank stops here)",
                       time_ + dt, error));
  }

 private:
  MPI_Comm comm_;
  int rank_;
  coupling::TimeSteppingSubdomain* fe_;  // rank 0 only
  double time_;
};

SlabCoupledModel::SlabCoupledModel(granular_mpi::SlabEngine& engine,
                                   coupling::TimeSteppingSubdomain* fe,
                                   continuum::CoupledSurface* surface,
                                   coupling::SurfaceElasticity elasticity,
                                   coupling::FeLoadSampling sampling,
                                   coupling::CoupledModelOptions options)
    : engine_(engine), options_(std::move(options)) {
  // Replicated checks first (every rank throws alike, before any collective call).
  if (options_.substeps < 0)
    throw std::invalid_argument(fmt::format(
        "SlabCoupledModel: options.substeps = {}; give K >= 1 DEM steps per FE step, or 0 for "
        "the automatic choice from the stiffest sphere-face contact",
        options_.substeps));
  MPI_Comm_dup(engine_.communicator(), &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &ranks_);
  int have = rank_ != 0 || fe != nullptr ? 1 : 0;
  MPI_Bcast(&have, 1, MPI_INT, 0, comm_);
  if (have == 0) {
    MPI_Comm_free(&comm_);
    throw std::invalid_argument(
        "SlabCoupledModel: rank 0 passed no FE subdomain; the FE runs on rank 0, which must "
        "pass it (the other ranks may pass null)");
  }
  // Rank 0's constants and FE time.
  std::array<double, 4> c{elasticity.youngs_modulus, elasticity.poisson_ratio,
                          sampling == coupling::FeLoadSampling::HeldConstant ? 1.0 : 0.0,
                          rank_ == 0 ? fe->time() : 0.0};
  MPI_Bcast(c.data(), 4, MPI_DOUBLE, 0, comm_);
  elasticity = {c[0], c[1]};
  sampling =
      c[2] != 0.0 ? coupling::FeLoadSampling::HeldConstant : coupling::FeLoadSampling::Trapezoidal;
  const double fe_time = c[3];
  // The surface's engine material, as CoupledModel derives it (the same on every rank).
  const int given = options_.surface_material;
  if (given < 0) {
    granular::Material m = options_.surface_contact;
    m.youngs_modulus = elasticity.youngs_modulus;
    m.poisson_ratio = elasticity.poisson_ratio;
    material_ = engine_.add_material(m);
  } else {
    if (static_cast<std::size_t>(given) >= engine_.material_count())
      throw std::invalid_argument(fmt::format(
          "SlabCoupledModel: options.surface_material = {} is not a material of the engine (it "
          "has {}); add it first or leave -1 to have it added",
          given, engine_.material_count()));
    const granular::Material& m = engine_.material(given);
    if (m.youngs_modulus != elasticity.youngs_modulus ||
        m.poisson_ratio != elasticity.poisson_ratio)
      throw std::invalid_argument(fmt::format(
          "SlabCoupledModel: engine material {} (options.surface_material) has E = {} Pa, nu = "
          "{}, the FE surface E = {} Pa, nu = {}; fix that material or leave -1",
          given, m.youngs_modulus, m.poisson_ratio, elasticity.youngs_modulus,
          elasticity.poisson_ratio));
    material_ = given;
  }
  surface_ = std::make_unique<RankSurface>(comm_, surface);
  coupling::FeSurfaceBoundaryOptions io = options_.interface;
  io.fe_load = sampling;
  io.material = material_;
  io.initial_time = fe_time;
  interface_ = std::make_shared<coupling::FeSurfaceBoundary>(*surface_, io);
  interface_index_ = engine_.add_boundary(interface_);
  dem_side_ = std::make_unique<DemSide>(engine_);
  fe_side_ = std::make_unique<FeSide>(comm_, rank_, rank_ == 0 ? fe : nullptr, fe_time);
}

SlabCoupledModel::~SlabCoupledModel() {
  driver_.reset();
  if (comm_ != MPI_COMM_NULL) MPI_Comm_free(&comm_);
}

void SlabCoupledModel::start() {
  if (driver_) return;
  engine_.step(0);  // resolves the time step (collective)
  const double dt = engine_.time_step();
  if (options_.dem_time_step > 0.0 && options_.dem_time_step != dt)
    throw std::invalid_argument(fmt::format(
        "SlabCoupledModel: options.dem_time_step = {} s, but the engine steps {} s; set "
        "EngineSettings::time_step (a SlabEngine's step is fixed) or leave 0",
        options_.dem_time_step, dt));
  coupling::SubcyclingOptions so;
  so.substeps = options_.substeps;
  so.dem_time_step = dt;
  so.energy_tolerance = options_.energy_tolerance;
  so.contact = stiffest_contact();
  so.log = rank_ == 0;  // every rank chose the same K (stiffest_contact is reduced)
  driver_ = std::make_unique<coupling::SubcyclingDriver>(*dem_side_, *fe_side_, *interface_, so);
}

coupling::InterfaceContact SlabCoupledModel::stiffest_contact() const {
  // Each rank's stiffest over its local engine (its own spheres and its ghosts, so
  // the union is every sphere), then the shortest duration over the ranks (MINLOC:
  // the lowest rank on a tie), broadcast from its rank: the serial engine's contact,
  // bit for bit, on every rank.
  const granular::Engine& local = engine_.local_engine();
  coupling::InterfaceContact mine;
  struct {
    double duration;
    int rank;
  } in{std::numeric_limits<double>::infinity(), rank_}, out{};
  if (local.sphere_count() > 0) {
    mine = coupling::stiffest_interface_contact(local, *interface_, options_.impact_velocity);
    in.duration = coupling::hertz_contact_duration(mine);
  }
  MPI_Allreduce(&in, &out, 1, MPI_DOUBLE_INT, MPI_MINLOC, comm_);
  if (!std::isfinite(out.duration))
    throw std::invalid_argument(
        "SlabCoupledModel: no rank holds a sphere; add the clumps before the first step");
  std::array<double, 7> c{mine.sphere_radius,         mine.sphere_mass,
                          mine.sphere_youngs_modulus, mine.sphere_poisson_ratio,
                          mine.face_youngs_modulus,   mine.face_poisson_ratio,
                          mine.impact_velocity};
  MPI_Bcast(c.data(), 7, MPI_DOUBLE, out.rank, comm_);
  return {c[0], c[1], c[2], c[3], c[4], c[5], c[6]};
}

const coupling::CoupledStepReport& SlabCoupledModel::step() {
  start();
  sum_over_ranks(driver_->step());
  return report_;
}

void SlabCoupledModel::sum_over_ranks(const coupling::CoupledStepReport& mine) {
  // Each rank's report is its spheres' share (its interface's impulses and work); the
  // FE work too is linear in the applied forces, and so are the drivers' running totals
  // of both works. Summed in rank order on every rank.
  constexpr int kN = 11;
  std::array<double, kN> d{};
  for (int k = 0; k < 3; ++k) {
    d[static_cast<std::size_t>(k)] = mine.applied.force[k];
    d[static_cast<std::size_t>(3 + k)] = mine.applied.moment[k];
  }
  d[6] = mine.applied.dem_work;
  d[7] = mine.dem_work;
  d[8] = mine.fe_work;
  d[9] = driver_->interface_work_dem();
  d[10] = driver_->interface_work_fe();
  std::vector<double> all(static_cast<std::size_t>(kN * ranks_));
  MPI_Allgather(d.data(), kN, MPI_DOUBLE, all.data(), kN, MPI_DOUBLE, comm_);
  std::array<double, kN> sum{};
  for (int k = 0; k < kN; ++k) sum[static_cast<std::size_t>(k)] = all[static_cast<std::size_t>(k)];
  for (int r = 1; r < ranks_; ++r)
    for (int k = 0; k < kN; ++k)
      sum[static_cast<std::size_t>(k)] += all[static_cast<std::size_t>(r * kN + k)];
  report_ = mine;
  report_.applied.force = Eigen::Vector3d(sum[0], sum[1], sum[2]);
  report_.applied.moment = Eigen::Vector3d(sum[3], sum[4], sum[5]);
  report_.applied.dem_work = sum[6];
  report_.dem_work = sum[7];
  report_.fe_work = sum[8];
  work_dem_ = sum[9];
  work_fe_ = sum[10];
}

void SlabCoupledModel::run_until(double end) {
  start();
  const double h = driver_->fe_time_step();
  while (time() + 0.5 * h <= end) step();
}

double SlabCoupledModel::time() const { return fe_side_->time(); }

double SlabCoupledModel::fe_time_step() const {
  if (!driver_)
    throw std::logic_error("SlabCoupledModel::fe_time_step: the driver is set up by start()");
  return driver_->fe_time_step();
}

const coupling::SubcyclingDriver& SlabCoupledModel::driver() const {
  if (!driver_) throw std::logic_error("SlabCoupledModel::driver: the driver is set up by start()");
  return *driver_;
}

namespace {
constexpr std::uint64_t kStateMagic = 0x3144454c50554f43ULL;  // "COUPLED1"
}  // namespace

void SlabCoupledModel::save(std::ostream& out) {
  start();
  engine_.save(out);
  // Every rank's driver (its totals and last report are its own share) onto rank 0.
  std::ostringstream mine(std::ios::binary);
  driver_->save(mine);
  const std::string d = mine.str();
  const int n = static_cast<int>(d.size());
  std::vector<int> counts(static_cast<std::size_t>(ranks_)),
      displs(static_cast<std::size_t>(ranks_));
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, comm_);
  int total = 0;
  for (int r = 0; r < ranks_; ++r) {
    displs[static_cast<std::size_t>(r)] = total;
    total += counts[static_cast<std::size_t>(r)];
  }
  std::string all(rank_ == 0 ? static_cast<std::size_t>(total) : 0, '\0');
  MPI_Gatherv(d.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, 0, comm_);
  if (rank_ != 0) return;
  // Magic, ranks, FE time, the total length of the drivers, each one's length, them.
  const auto put = [&out](const auto& v) {
    out.write(reinterpret_cast<const char*>(&v), sizeof(v));
  };
  put(kStateMagic);
  put(static_cast<std::uint64_t>(ranks_));
  put(fe_side_->time());
  put(static_cast<std::uint64_t>(total));
  for (int c : counts) put(static_cast<std::uint64_t>(c));
  out.write(all.data(), static_cast<std::streamsize>(all.size()));
  if (!out) throw std::runtime_error("SlabCoupledModel::save: writing the state failed");
}

void SlabCoupledModel::load(std::istream& in) {
  start();
  // Rank 0 reads its header and tells the others what it found (the same refusal on
  // every rank) before the engine's collective load.
  std::array<double, 3> head{0.0, 0.0, 0.0};  // ranks (0: not a state), FE time, bytes
  std::vector<std::uint64_t> counts;
  std::string all;
  // The engine's checkpoint comes first in the stream.
  engine_.load(in);
  if (rank_ == 0) {
    std::uint64_t magic = 0, ranks = 0, total = 0;
    double t = 0.0;
    in.read(reinterpret_cast<char*>(&magic), sizeof(magic));
    in.read(reinterpret_cast<char*>(&ranks), sizeof(ranks));
    in.read(reinterpret_cast<char*>(&t), sizeof(t));
    in.read(reinterpret_cast<char*>(&total), sizeof(total));
    if (in && magic == kStateMagic && ranks >= 1 && ranks < (1u << 24) && total < (1ull << 31)) {
      counts.resize(static_cast<std::size_t>(ranks));
      in.read(reinterpret_cast<char*>(counts.data()),
              static_cast<std::streamsize>(counts.size() * sizeof(std::uint64_t)));
      all.resize(static_cast<std::size_t>(total));
      in.read(all.data(), static_cast<std::streamsize>(all.size()));
      if (in) head = {static_cast<double>(ranks), t, static_cast<double>(total)};
    }
  }
  MPI_Bcast(head.data(), 3, MPI_DOUBLE, 0, comm_);
  if (head[0] == 0.0)
    throw std::runtime_error(
        "SlabCoupledModel::load: no coupled state follows the engine's checkpoint (bad magic "
        "or truncated; write it with SlabCoupledModel::save)");
  if (head[0] != static_cast<double>(ranks_))
    throw std::runtime_error(fmt::format(
        "SlabCoupledModel::load: the state was saved on {} ranks, this run has {}; resume a "
        "coupled run on the rank count that saved it (each rank's interface holds its own "
        "spheres' share of the hand-off)",
        head[0], ranks_));
  // Rank r's driver state to rank r.
  std::vector<int> sizes(static_cast<std::size_t>(ranks_)),
      displs(static_cast<std::size_t>(ranks_));
  if (rank_ == 0) {
    int at = 0;
    for (int r = 0; r < ranks_; ++r) {
      sizes[static_cast<std::size_t>(r)] = static_cast<int>(counts[static_cast<std::size_t>(r)]);
      displs[static_cast<std::size_t>(r)] = at;
      at += sizes[static_cast<std::size_t>(r)];
    }
  }
  int n = 0;
  MPI_Scatter(sizes.data(), 1, MPI_INT, &n, 1, MPI_INT, 0, comm_);
  std::string d(static_cast<std::size_t>(n), '\0');
  MPI_Scatterv(all.data(), sizes.data(), displs.data(), MPI_BYTE, d.data(), n, MPI_BYTE, 0, comm_);
  std::string error;
  try {
    std::istringstream ds(d, std::ios::binary);
    driver_->load(ds);
  } catch (const std::exception& e) {
    error = e.what();
  }
  int bad = error.empty() ? 0 : ranks_ - rank_, worst = 0;
  MPI_Allreduce(&bad, &worst, 1, MPI_INT, MPI_MAX, comm_);
  if (worst > 0)
    throw granular_mpi::RankFailure(
        ranks_ - worst,
        fmt::format("SlabCoupledModel::load: rank {} could not read its driver's state{}{}",
                    ranks_ - worst, error.empty() ? "" : ": ", error));
  fe_side_->set_time(head[1]);
  sum_over_ranks(driver_->last_step());
}

}  // namespace trackbed::coupling_mpi
