// Cost of the ballast–embankment interface on the reference slice (DESIGN.md
// §6, issue 6): the FE face set's broad phase, narrow phase and nodal-force
// accumulation per DEM step as a share of the DEM step, and the FE step
// amortised over its K = 40 DEM steps as a share of the coupled step.
//
// Setup: the reference substructure mesh (1,280 hex20 / 6,677 nodes, the
// embankment Drucker–Prager, the foundation linear elastic, Newmark), its
// "embankment_top" face set coupled; 10,080 spheres of radius 12.5 mm on a
// slightly overlapping cubic lattice over the 2.0 m x 0.23 m embankment top
// (the reference ballast's sphere count and layer volume), the bottom layer
// resting on the faces (arg resting: see below). With TRACKBED_BENCH_SMOKE set: a 4 x 2 x 2 box and
// 8 x 4 x 3 spheres.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <vector>

#include "trackbed/continuum/face_set_surface.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/coupling/fe_surface_boundary.hpp"
#include "trackbed/coupling/subcycling.hpp"
#include "trackbed/coupling/subdomains.hpp"
#include "trackbed/granular/contact_model.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/spatial_order.hpp"
#include "trackbed/granular/walls.hpp"

namespace {

namespace cn = trackbed::continuum;
namespace gr = trackbed::granular;
namespace cp = trackbed::coupling;
using Clock = std::chrono::steady_clock;

/// CPU time of the whole process (all threads) [s]: on a loaded machine the
/// steadier measure of the work done (OMP_WAIT_POLICY=passive, so that idle
/// OpenMP workers do not spin).
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool smoke() { return std::getenv("TRACKBED_BENCH_SMOKE") != nullptr; }

/// Timed coupled steps per run: 3, or TRACKBED_BENCH_COUPLED_STEPS (e.g. 100
/// for a perf profile in which the timed loop outweighs the setup).
int coupled_steps() {
  const char* s = std::getenv("TRACKBED_BENCH_COUPLED_STEPS");
  const int n = s != nullptr ? std::atoi(s) : 0;
  return n > 0 ? n : 3;
}

/// Cost of the timing probe itself: reading the process CPU clock is a system
/// call (~0.3-2 us, more than the steady clock's ~50 ns), made twice per timed
/// boundary call, three calls per DEM step. Measured once (median of 1001 empty
/// probes) and taken off the interface and DEM-step figures.
struct ProbeCost {
  double wall = 0.0;  ///< wall time of one empty probe, all four clock reads [s]
  double cpu = 0.0;   ///< CPU time an empty probe reports between its CPU reads [s]
};

ProbeCost measure_probe_cost() {
  std::vector<double> wall, cpu;
  for (int k = 0; k < 1001; ++k) {
    const auto w0 = Clock::now();
    const double c0 = process_cpu_seconds();
    const auto t0 = Clock::now();
    const auto t1 = Clock::now();
    const double c1 = process_cpu_seconds();
    const auto w1 = Clock::now();
    benchmark::DoNotOptimize(t1 - t0);
    wall.push_back(std::chrono::duration<double>(w1 - w0).count());
    cpu.push_back(c1 - c0);
  }
  std::nth_element(wall.begin(), wall.begin() + 500, wall.end());
  std::nth_element(cpu.begin(), cpu.begin() + 500, cpu.end());
  return {wall[500], cpu[500]};
}

/// Forwards to the FE face set and times every call the engine makes on it:
/// the CPU reads outside the wall reads, so that the wall interval holds only
/// the call; the CPU interval holds the call plus what an empty probe reports
/// (subtracted at the end).
class TimedBoundary final : public gr::Boundary {
 public:
  explicit TimedBoundary(std::shared_ptr<cp::FeSurfaceBoundary> inner) : inner_(std::move(inner)) {}
  [[nodiscard]] std::string name() const override { return inner_->name(); }
  [[nodiscard]] int material() const override { return inner_->material(); }
  void begin_step(double time, double dt) override {
    if (stand_in) return stand_in->begin_step(time, dt);
    if (replay) return;
    timed([&] { inner_->begin_step(time, dt); });
  }
  void find_contacts(const gr::SphereView& spheres, double range,
                     std::vector<gr::BoundaryContact>& out) override {
    if (stand_in) return stand_in->find_contacts(spheres, range, out);
    timed([&] { inner_->find_contacts(spheres, range, out); });
  }
  void apply_contact_forces(std::span<const gr::BoundaryContact> contacts,
                            std::span<const Eigen::Vector3d> force) override {
    if (stand_in) return stand_in->apply_contact_forces(contacts, force);
    timed([&] { inner_->apply_contact_forces(contacts, force); });
  }
  // The engine's path: the serial calls timed as above; the per-part calls inside
  // the engine's force region with the steady clock only (a CPU-clock read is a
  // system call), per part; each step adds the slowest part's time to the wall
  // figure (the parts run at once) and all parts' time to the CPU figure.
  [[nodiscard]] double contact_cost() const override { return inner_->contact_cost(); }
  [[nodiscard]] bool finds_contacts_by_range() const override {
    return inner_->finds_contacts_by_range();
  }
  void prepare_contacts(const gr::SphereView& spheres, double range, int parts) override {
    if (stand_in) return stand_in->prepare_contacts(spheres, range, parts);
    if (replay) return;
    part_seconds_.assign(static_cast<std::size_t>(std::max(parts, 1)), PartTime{});
    // Sized here, serially: the parts record at once, each into its own entry.
    if (recorded_.size() < part_seconds_.size()) recorded_.resize(part_seconds_.size());
    timed([&] { inner_->prepare_contacts(spheres, range, parts); });
  }
  void find_contacts_in(const gr::SphereView& spheres, double range, int part, std::int32_t first,
                        std::int32_t last, std::vector<gr::BoundaryContact>& out) override {
    if (stand_in) return stand_in->find_contacts_in(spheres, range, part, first, last, out);
    const auto p = static_cast<std::size_t>(part);
    if (replay) {
      // The recorded contacts on their tangent planes, frozen: the gap follows the
      // centre's normal motion, the point its tangential one (no broad or narrow
      // phase, no inverse mapping).
      if (p >= recorded_.size()) return;
      for (const Recorded& rc : recorded_[p]) {
        if (rc.contact.sphere < first || rc.contact.sphere >= last) continue;
        const Eigen::Vector3d d =
            spheres.position[static_cast<std::size_t>(rc.contact.sphere)] - rc.centre;
        gr::BoundaryContact c = rc.contact;
        const double dn = c.normal.dot(d);
        c.gap += dn;
        c.point += d - dn * c.normal;
        out.push_back(c);
      }
      return;
    }
    part_timed(part, [&] { inner_->find_contacts_in(spheres, range, part, first, last, out); });
    if (record && p < recorded_.size()) {
      recorded_[p].clear();
      for (const auto& c : out)
        recorded_[p].push_back({c, spheres.position[static_cast<std::size_t>(c.sphere)]});
    }
  }
  void apply_contact_forces_in(int part, std::span<const gr::BoundaryContact> contacts,
                               std::span<const Eigen::Vector3d> force) override {
    if (stand_in) return stand_in->apply_contact_forces_in(part, contacts, force);
    if (replay) return;
    part_timed(
        part, [&] { inner_->apply_contact_forces_in(part, contacts, force); }, true);
  }
  void finish_contact_forces() override {
    if (stand_in) return stand_in->finish_contact_forces();
    if (replay) return;
    timed([&] { inner_->finish_contact_forces(); });
    double slowest = 0.0, all = 0.0;
    for (const PartTime& p : part_seconds_) {
      slowest = std::max(slowest, p.seconds);
      all += p.seconds;
      apply_seconds += p.apply;
    }
    seconds += slowest;
    cpu_seconds += all;
    part_seconds += slowest;
  }
  void end_step(double time, double dt) override {
    if (stand_in) return stand_in->end_step(time, dt);
    if (replay) return;
    inner_->end_step(time, dt);
  }
  [[nodiscard]] Eigen::Vector3d force() const override { return inner_->force(); }
  [[nodiscard]] Eigen::Vector3d moment() const override { return inner_->moment(); }
  double seconds = 0.0;      ///< wall time in the interface calls [s]
  double cpu_seconds = 0.0;  ///< process CPU time in them, probe cost included [s]
  std::int64_t calls = 0;    ///< timed serial calls (each with the CPU-clock probe)
  /// When set, every call goes to this boundary instead (a rigid plane where the
  /// FE top is): the DEM step without the FE interface, for the difference.
  std::shared_ptr<gr::Boundary> stand_in;
  double part_seconds = 0.0;  ///< of `seconds`: the slowest part's calls, summed over steps [s]
  /// record: the next range calls keep their contacts (and the spheres' centres);
  /// replay: the range calls return those instead of calling the face set, and the
  /// other calls do nothing (the DEM step without the interface's work, for the
  /// direct difference).
  bool record = false, replay = false;
  double apply_seconds = 0.0;  ///< all parts' nodal-force calls, summed over steps [s]

 private:
  struct Recorded {
    gr::BoundaryContact contact;
    Eigen::Vector3d centre;
  };
  std::vector<std::vector<Recorded>> recorded_;
  struct alignas(64) PartTime {  // one cache line per part: the parts time at once
    double seconds = 0.0;
    double apply = 0.0;  // of seconds: the nodal-force calls
  };
  template <class F>
  void part_timed(int part, F&& f, bool apply = false) {
    const auto t0 = Clock::now();
    f();
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    part_seconds_[static_cast<std::size_t>(part)].seconds += dt;
    if (apply) part_seconds_[static_cast<std::size_t>(part)].apply += dt;
  }
  std::vector<PartTime> part_seconds_;

  template <class F>
  void timed(F&& f) {
    const double c0 = process_cpu_seconds();
    const auto t0 = Clock::now();
    f();
    const auto t1 = Clock::now();
    const double c1 = process_cpu_seconds();
    seconds += std::chrono::duration<double>(t1 - t0).count();
    cpu_seconds += c1 - c0;
    ++calls;
  }
  std::shared_ptr<cp::FeSurfaceBoundary> inner_;
};

/// The sphere–face contact law of one DEM step, which the engine evaluates
/// inside its force region (not in a boundary call, so TimedBoundary cannot
/// see it): the engine's loop body over the step's FE-face contacts (history
/// copy, relative velocity at the contact point, the Hertz / viscoelastic /
/// Coulomb kernel of the benchmark's contact model, force and history
/// stores), replayed serially over the contacts of the last step. Returns the
/// median wall time of one pass [s] (serial: its CPU time).
double contact_law_seconds(const gr::Engine& engine, int face_material, double dt) {
  std::vector<gr::ContactRecord> records;
  for (const auto& r : engine.contacts())
    if (r.boundary >= 0) records.push_back(r);
  const std::size_t n = records.size();
  if (n == 0) return 0.0;
  const int sphere_material = engine.sphere_materials()[0];
  const gr::PairMaterial pm =
      gr::mix(engine.material(sphere_material), engine.material(face_material));
  gr::PairConstants p;
  p.normal.effective_modulus = pm.effective_modulus;
  p.tangential.effective_shear = pm.effective_shear;
  p.tangential.friction = pm.friction;
  p.damping.damping_time = pm.damping_time;
  p.damping.hertz_damping_number = gr::hertz_damping_number(pm.restitution);
  p.damping.reference_impact_speed = engine.settings().contact.reference_impact_speed;
  std::vector<Eigen::Vector3d> x(n), v(n), w(n), force(n);
  std::vector<double> radius(n), mass(n);
  for (std::size_t k = 0; k < n; ++k) {
    const gr::ClumpState st = engine.clump_state(records[k].sphere_a);  // one-sphere clumps
    x[k] = st.position;
    v[k] = st.velocity;
    w[k] = st.angular_velocity;
    radius[k] = engine.sphere_radii()[static_cast<std::size_t>(records[k].sphere_a)];
    mass[k] = st.mass;
  }
  std::vector<gr::ContactHistory> hist(n), new_hist(n);
  auto pass = [&] {
    for (std::size_t k = 0; k < n; ++k) {
      gr::ContactHistory h = hist[k];
      gr::ContactGeometry g;
      g.normal = records[k].normal;
      g.overlap = records[k].overlap;
      const Eigen::Vector3d arm = records[k].point - x[k];
      g.velocity = v[k] + w[k].cross(arm);  // held faces: at rest
      g.effective_radius = radius[k];
      g.sqrt_effective_radius = std::sqrt(radius[k]);
      g.effective_mass = mass[k];
      const gr::ContactForce cf =
          gr::contact_force<gr::HertzNormal, gr::ViscoelasticDamping, gr::CoulombHistoryTangential>(
              p, g, h, dt);
      force[k] = -cf.force;
      new_hist[k] = h;
    }
  };
  pass();  // first touch: calibrates the per-contact damping times
  hist = new_hist;
  std::vector<double> times;
  for (int r = 0; r < 41; ++r) {
    const auto t0 = Clock::now();
    pass();
    times.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    benchmark::DoNotOptimize(force.data());
  }
  std::nth_element(times.begin(), times.begin() + 20, times.end());
  return times[20];
}

void BM_ReferenceSliceInterface(benchmark::State& state) {
  const bool small = smoke();
  // ---- FE side ----
  cn::Mesh mesh;
  std::string top = "embankment_top";
  std::vector<cn::Region> regions;
  double z_top = 1.0, x0 = 1.0, lx = 2.0, ly = 0.23;
  if (small) {
    cn::BoxMeshSpec spec;
    spec.lengths = Eigen::Vector3d(0.4, 0.2, 0.2);
    spec.nx = 4;
    spec.ny = 2;
    spec.nz = 2;
    mesh = cn::make_box_mesh(spec);
    top = "z_max";
    regions = {{cn::LinearElastic{25e6, 0.3}, 2000.0}};
    z_top = 0.2, x0 = 0.0, lx = 0.4, ly = 0.2;
  } else {
    mesh = cn::make_track_substructure_mesh();
    cn::DruckerPrager dp;
    dp.youngs_modulus = 25e6;
    dp.poisson_ratio = 0.3;
    dp.cohesion = 10e3;
    dp.friction_angle = 15.0 * std::numbers::pi / 180.0;
    // Arg 0: the reference embankment (Drucker-Prager, Newton in each FE step);
    // arg 1: linear elastic (one solve per FE step with the reused factor).
    if (state.range(0) == 0) {
      regions = {{cn::LinearElastic{300e6, 0.3}, 2700.0}, {dp, 2000.0}};
    } else {
      regions = {{cn::LinearElastic{300e6, 0.3}, 2700.0}, {cn::LinearElastic{25e6, 0.3}, 2000.0}};
    }
  }
  cn::Model model(std::move(mesh), regions);
  if (small) {
    model.fix_node_set("z_min", {true, true, true});
  } else {
    model.fix_node_set("x_min", {true, false, false});
    model.fix_node_set("x_max", {true, false, false});
    model.fix_node_set("y_min", {false, true, false});
    model.fix_node_set("y_max", {false, true, false});
    model.fix_node_set("bottom", {false, false, true});
  }
  // Arg held = 1: the force sampling of the track model (apps/trackbed): the DEM
  // window's average held over the FE step, which costs the FE step a solve with
  // the mass matrix (the acceleration jump); 0: the end-of-step (trapezoidal) one.
  const bool held = !small && state.range(2) == 1;
  cn::DynamicOptions fopt;
  if (held) fopt.extra_force_sampling = cn::ExtraForceSampling::HeldConstant;
  fopt.newton.modified = true;            // reuse the elastic factorisation (DESIGN.md §4)
  fopt.newton.residual_tolerance = 1e-6;  // modified Newton converges linearly
  fopt.newton.max_iterations = 60;
  cn::Newmark solver(model, fopt);
  solver.initialize(0.0);
  cn::FaceSetSurface surface(solver, top);

  // ---- DEM side ----
  gr::EngineSettings settings;
  settings.threads = 0;
  gr::Engine engine(settings);
  const int mat = engine.add_material(gr::Material{});
  gr::Material face_material;
  face_material.youngs_modulus = 25e6;
  face_material.poisson_ratio = 0.3;
  const int fmat = engine.add_material(face_material);
  // Arg 1 (resting) = 0: the lattice overlaps by 0.1 mm (sphere-sphere) and
  // 20 um (faces): contact forces of ~300 N, a hundred times the bed's weight,
  // so the layer springs apart and hammers the faces (a heavy, yielding load
  // on the embankment). 1: overlaps of 2 um, contact forces of the order of
  // the column weight above (~1 N): a bed resting on the embankment.
  const bool resting = !small && state.range(1) == 1;
  const double r = 0.0125, spacing = resting ? 2.0 * r - 2e-6 : 0.0249;
  const double face_overlap = resting ? 2e-6 : 2e-5;
  const int tmpl = engine.add_template(gr::ClumpTemplate::sphere(r, 2545.0, mat));
  const int nx = small ? 8 : 80, ny = small ? 4 : 9, nz = small ? 3 : 14;
  // Numbered as apps/trackbed numbers its bed: along the long axis
  // (granular::spatial_order, cells of one stone), so that each thread part is a
  // cross-section of the bed with its share of the face contacts.
  std::vector<Eigen::Vector3d> centres;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        centres.emplace_back(x0 + lx * (i + 0.5) / nx, ly * (j + 0.5) / ny,
                             z_top + r - face_overlap + spacing * k);
  for (const auto k : gr::spatial_order(centres, 2.0 * r)) {
    gr::ClumpInit init;
    init.position = centres[static_cast<std::size_t>(k)];
    engine.add_clump(tmpl, init);
  }
  cp::FeSurfaceBoundaryOptions bopt;
  bopt.material = fmat;
  if (held) bopt.fe_load = cp::FeLoadSampling::HeldConstant;
  auto iface = std::make_shared<cp::FeSurfaceBoundary>(surface, bopt);
  auto timed = std::make_shared<TimedBoundary>(iface);
  engine.add_boundary(timed);
  const double dt = engine.estimate_time_step();
  engine.set_time_step(dt);
  cp::GranularSubdomain dem(engine);
  cp::NewmarkSubdomain fe(solver);
  constexpr int kSubsteps = 40;
  // Warm-up coupled step outside the timing: neighbour lists, broad phase, and
  // the FE factorisation (reused afterwards).
  for (int k = 0; k < kSubsteps; ++k) dem.advance(dt);
  iface->hand_off_nodal_forces();
  fe.advance(kSubsteps * dt);
  iface->read_fe_state(fe.time());
  timed->seconds = 0.0;
  timed->cpu_seconds = 0.0;
  timed->calls = 0;
  timed->part_seconds = 0.0;
  timed->apply_seconds = 0.0;
  const ProbeCost probe = measure_probe_cost();

  double dem_seconds = 0.0, fe_seconds = 0.0, dem_cpu = 0.0, fe_cpu = 0.0;
  const std::int64_t builds0 = engine.neighbor_stats().builds;
  std::int64_t dem_steps = 0, fe_steps = 0, newton = 0, tangent = 0;
  for (auto _ : state) {
    // One coupled step (DESIGN.md §5): K DEM steps, hand-off, FE step, read back.
    const auto t0 = Clock::now();
    const double c0 = process_cpu_seconds();
    for (int k = 0; k < kSubsteps; ++k) dem.advance(dt);
    const auto t1 = Clock::now();
    const double c1 = process_cpu_seconds();
    iface->hand_off_nodal_forces();
    fe.advance(kSubsteps * dt);
    iface->read_fe_state(fe.time());
    newton += fe.last_report().iterations;
    tangent += fe.last_report().tangent_iterations;
    const auto t2 = Clock::now();
    const double c2 = process_cpu_seconds();
    dem_cpu += c1 - c0;
    fe_cpu += c2 - c1;
    dem_seconds += std::chrono::duration<double>(t1 - t0).count();
    fe_seconds += std::chrono::duration<double>(t2 - t1).count();
    dem_steps += kSubsteps;
    ++fe_steps;
  }
  // What the issue counts as the interface: the boundary calls (broad phase,
  // narrow phase, nodal-force accumulation) and the sphere–face contact law,
  // the latter from a serial replay (its share of the engine's force region:
  // the replay's time over the threads for wall, the replay's time for CPU).
  // The probe's own cost comes off the calls and the DEM step.
  const auto steps = static_cast<double>(dem_steps);
  const double calls_per_step = static_cast<double>(timed->calls) / steps;
  const double law = contact_law_seconds(engine, fmat, dt);
  // The FE interface's cost to the DEM step, directly: the same engine with a rigid
  // plane at the FE top in place of the face set (the bed keeps its support and its
  // contacts) for as many DEM steps as were timed, its wall time per DEM step against
  // the coupled one (imbalance between the threads included). The plane's own
  // contact law and reaction stay in the plane's step, so the difference leaves out
  // about the contact-law part of the interface.
  timed->stand_in = std::make_shared<gr::PlaneWall>(
      "fe top (stand-in)", Eigen::Vector3d(0.0, 0.0, z_top), Eigen::Vector3d::UnitZ(), fmat);
  const std::int64_t coupled_builds = engine.neighbor_stats().builds - builds0;
  const double coordination = engine.coordination_number();
  for (int k = 0; k < kSubsteps; ++k) dem.advance(dt);  // the plane's contacts come in
  const std::int64_t plane_builds0 = engine.neighbor_stats().builds;
  const auto m0 = Clock::now();
  const std::int64_t plane_steps = std::max<std::int64_t>(3 * kSubsteps, dem_steps);
  for (std::int64_t k = 0; k < plane_steps; ++k) dem.advance(dt);
  const double dem_step_plane =
      std::chrono::duration<double>(Clock::now() - m0).count() / static_cast<double>(plane_steps);
  const std::int64_t plane_builds = engine.neighbor_stats().builds - plane_builds0;
  const double plane_coordination = engine.coordination_number();
  timed->stand_in.reset();
  const double threads = std::max(1, omp_get_max_threads());
  const double dem_step = dem_seconds / steps - calls_per_step * probe.wall;
  const double calls_step = timed->seconds / steps;
  const double iface_step = calls_step + law / threads;
  const double fe_step = fe_seconds / static_cast<double>(fe_steps);
  state.counters["spheres"] = static_cast<double>(engine.sphere_count());
  state.counters["faces"] = static_cast<double>(surface.faces().size());
  state.counters["contacts"] = static_cast<double>(iface->stats().contacts);
  state.counters["narrow_tests_per_contact"] =
      static_cast<double>(iface->stats().narrow_phase_tests) /
      static_cast<double>(std::max<std::int64_t>(1, iface->stats().contacts));
  state.counters["candidate_spheres"] = static_cast<double>(iface->candidate_spheres());
  state.counters["dem_step_ms"] = 1e3 * dem_step;
  state.counters["interface_ms_per_dem_step"] = 1e3 * iface_step;
  state.counters["interface_calls_ms_per_dem_step"] = 1e3 * calls_step;
  state.counters["interface_part_calls_ms_per_dem_step"] = 1e3 * timed->part_seconds / steps;
  // Of all parts' calls: the nodal-force accumulation (eqs (12)-(18)).
  state.counters["cpu_interface_nodal_ms_per_dem_step"] = 1e3 * timed->apply_seconds / steps;
  state.counters["contact_law_serial_ms_per_dem_step"] = 1e3 * law;
  state.counters["fe_step_ms"] = 1e3 * fe_step;
  state.counters["fe_factor_blocks"] = solver.reused_factor_blocks();
  state.counters["fe_mass_factor_blocks"] = solver.mass_factor_blocks();
  state.counters["newton_per_fe_step"] =
      static_cast<double>(newton) / static_cast<double>(fe_steps);
  state.counters["tangent_per_fe_step"] =
      static_cast<double>(tangent) / static_cast<double>(fe_steps);
  state.counters["interface_share_of_dem_step"] = iface_step / dem_step;
  state.counters["dem_step_plane_ms"] = 1e3 * dem_step_plane;
  // Neighbour-list builds per 1,000 DEM steps and the coordination number at the
  // end, coupled and with the plane: the plane's bed is not the coupled one (at
  // rest on the plane at the undeformed FE top it loses most of its contacts),
  // so the "over plane" difference holds more than the interface.
  state.counters["list_builds_per_kstep"] = 1e3 * static_cast<double>(coupled_builds) / steps;
  state.counters["plane_list_builds_per_kstep"] =
      1e3 * static_cast<double>(plane_builds) / static_cast<double>(plane_steps);
  state.counters["coordination"] = coordination;
  state.counters["plane_coordination"] = plane_coordination;
  state.counters["interface_over_plane_ms_per_dem_step"] = 1e3 * (dem_step - dem_step_plane);
  state.counters["interface_over_plane_share_of_dem_step"] = (dem_step - dem_step_plane) / dem_step;
  state.counters["fe_share_of_coupled_step"] = fe_step / (kSubsteps * dem_step + fe_step);
  // The same from process CPU time (all threads): steadier on a loaded machine.
  const double dem_step_cpu = dem_cpu / steps - calls_per_step * probe.wall;
  const double calls_step_cpu = timed->cpu_seconds / steps - calls_per_step * probe.cpu;
  const double iface_step_cpu = calls_step_cpu + law;
  const double fe_step_cpu = fe_cpu / static_cast<double>(fe_steps);
  state.counters["cpu_dem_step_ms"] = 1e3 * dem_step_cpu;
  state.counters["cpu_interface_ms_per_dem_step"] = 1e3 * iface_step_cpu;
  state.counters["cpu_interface_calls_ms_per_dem_step"] = 1e3 * calls_step_cpu;
  state.counters["probe_us"] = 1e6 * probe.wall;
  state.counters["cpu_fe_step_ms"] = 1e3 * fe_step_cpu;
  state.counters["cpu_interface_share_of_dem_step"] = iface_step_cpu / dem_step_cpu;
  state.counters["cpu_fe_share_of_coupled_step"] =
      fe_step_cpu / (kSubsteps * dem_step_cpu + fe_step_cpu);

  // The interface's cost to the DEM step, directly: windows of K DEM steps with
  // the face set (no FE step between them) alternated with windows that replay
  // the last step's boundary contacts on frozen tangent planes, the bed and its
  // contacts the same. The difference is the broad phase, inverse mapping and
  // nodal-force accumulation; the contact law runs in both (it is in
  // contact_law_serial_ms_per_dem_step). Each window's first step is left out.
  double faces_s = 0.0, replay_s = 0.0;
  std::int64_t timed_steps = 0;
  const int windows = std::max<int>(4, static_cast<int>(fe_steps));
  for (int w = 0; w < windows; ++w) {
    dem.advance(dt);
    const auto a0 = Clock::now();
    for (int k = 1; k < kSubsteps; ++k) {
      timed->record = k == kSubsteps - 1;
      dem.advance(dt);
    }
    timed->record = false;
    const auto a1 = Clock::now();
    timed->replay = true;
    dem.advance(dt);
    const auto a2 = Clock::now();
    for (int k = 1; k < kSubsteps; ++k) dem.advance(dt);
    const auto a3 = Clock::now();
    timed->replay = false;
    faces_s += std::chrono::duration<double>(a1 - a0).count();
    replay_s += std::chrono::duration<double>(a3 - a2).count();
    timed_steps += kSubsteps - 1;
  }
  const double faces_step = faces_s / static_cast<double>(timed_steps);
  const double replay_step = replay_s / static_cast<double>(timed_steps);
  state.counters["dem_step_faces_ms"] = 1e3 * faces_step;
  state.counters["dem_step_replay_ms"] = 1e3 * replay_step;
  state.counters["interface_direct_share_of_dem_step"] = (faces_step - replay_step) / faces_step;
  {
    // The interface kernels alone on the frozen bed (one part, serial, warm starts
    // exact): ns per contact of the narrow phase and of the nodal forces, the
    // figures to tune them by (steadier than the shares, which the DEM's noise
    // enters).
    const gr::SphereView view{engine.sphere_positions(), engine.sphere_velocities(),
                              engine.sphere_radii(), 987654321, engine.neighbor_stats().skin};
    std::vector<gr::BoundaryContact> out;
    std::vector<Eigen::Vector3d> forces;
    const auto n = static_cast<std::int32_t>(engine.sphere_count());
    // (TRACKBED_BENCH_FROZEN_REPS overrides the 300 repetitions, e.g. for a profile.)
    const char* fr = std::getenv("TRACKBED_BENCH_FROZEN_REPS");
    const int reps = smoke() ? 3 : (fr != nullptr && std::atoi(fr) > 0 ? std::atoi(fr) : 300);
    double narrow = 0.0, nodal = 0.0;
    for (int k = 0; k < reps; ++k) {
      iface->begin_step(engine.time(), dt);
      iface->prepare_contacts(view, 0.0, 1);
      out.clear();
      const auto m0 = Clock::now();
      iface->find_contacts_in(view, 0.0, 0, 0, n, out);
      const auto m1 = Clock::now();
      forces.assign(out.size(), Eigen::Vector3d(0.0, 0.0, -1.0));
      iface->apply_contact_forces_in(0, out, forces);
      const auto m2 = Clock::now();
      iface->finish_contact_forces();
      iface->end_step(engine.time(), dt);
      narrow += std::chrono::duration<double>(m1 - m0).count();
      nodal += std::chrono::duration<double>(m2 - m1).count();
    }
    const double contacts = static_cast<double>(std::max<std::size_t>(1, out.size()));
    state.counters["frozen_narrow_ns_per_contact"] = 1e9 * narrow / reps / contacts;
    state.counters["frozen_nodal_ns_per_contact"] = 1e9 * nodal / reps / contacts;
  }
}
BENCHMARK(BM_ReferenceSliceInterface)
    ->ArgNames({"linear_fe", "resting", "held"})
    ->Args({0, 0, 0})
    ->Args({1, 0, 0})
    ->Args({0, 1, 0})
    ->Args({1, 1, 0})
    ->Args({0, 1, 1})
    ->Args({1, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(coupled_steps());

}  // namespace
