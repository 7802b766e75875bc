#pragma once
// Internal: the coupled track model's class (model_track*.cpp define its parts).
//
// The coupled ballasted-track model of DESIGN.md §6: clump templates, the FE
// substructure with its geostatic state, the ballast poured and settled on
// the embankment (cached), the sleeper seated, then the cyclic load, with the
// DEM and FE sides subcycled through the coupling library (DESIGN.md §5).
// Its parts, one file each: the bed (model_track_bed.cpp), the substructure
// (model_track_fe.cpp), the coupled model and the seating
// (model_track_seat.cpp), the loaded stage (model_track_load.cpp), the
// outputs (model_track_output.cpp) and the checkpoint
// (model_track_checkpoint.cpp); model_track.cpp runs the stages in order.

#include "trackbed/app/simulation.hpp"
#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>

#include <trackbed/continuum/mesh_lookup.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/newmark.hpp>
#include <trackbed/continuum/vtu.hpp>
#include <trackbed/coupling/coupled_model.hpp>
#include <trackbed/coupling/rail_on_sleepers.hpp>
#include <trackbed/coupling/rail_step_observer.hpp>
#include <trackbed/granular/ballast_pack.hpp>
#include <trackbed/granular/engine.hpp>
#include <trackbed/granular/gradation.hpp>
#include <trackbed/granular/rest.hpp>
#include <trackbed/granular/template_library.hpp>
#include <trackbed/granular/walls.hpp>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace trackbed::app::detail {

namespace g = trackbed::granular;
namespace c = trackbed::continuum;
namespace cp = trackbed::coupling;

/// The track's bookkeeping of each DEM sub-step (a coupling::CoupledStepObserver):
/// the sleeper load's and the held shoulders' vertical impulses, the momentum
/// columns of the time series.
struct TrackImpulses final : cp::CoupledStepObserver {
  /// The vertical load on the sleeper at DEM time t [N] (upward positive), whose
  /// impulse is booked per step as the engine applies it, at t_n + dt.
  std::function<double(double)> load_z;
  /// Boundaries whose vertical impulse is booked (the held shoulders).
  std::vector<int> walls;
  /// Impulse of the sleeper load since the start [N s].
  double load_impulse_z = 0.0;
  /// Vertical impulse of the spheres on `walls` since the start [N s].
  double wall_impulse_z = 0.0;
  /// The track section's rail (null for the slice and before it is laid): a
  /// coupling::RailStepObserver advances it after every DEM step, then calls
  /// this, which books its pads' vertical forces on the sleepers with the
  /// load's impulse.
  const cp::RailOnSleepers* rail = nullptr;
  void dem_step_done(const g::Engine& e, double dt) override {
    load_impulse_z += load_z(e.time()) * dt;
    for (const int b : walls) wall_impulse_z += e.boundary(b).force().z() * dt;
    if (rail == nullptr) return;
    // The pad is each sleeper's only spring-dashpot load, along +z.
    const Eigen::VectorXd& f = rail->rail_seat_forces();
    for (int j = 0; j < rail->sleeper_count(); ++j) {
      load_impulse_z += rail->sleeper(j)->spring_dashpot_force(0) * dt;
      max_seat_force[static_cast<std::size_t>(j)] =
          std::max(max_seat_force[static_cast<std::size_t>(j)], f[j]);
    }
    end_seat_impulse += rail->end_seat_forces().sum() * dt;
    if (after_rail) after_rail(dt);
  }
  /// Called after each rail step with the DEM step [s] (the section's
  /// extension ground, lay_rail).
  std::function<void(double)> after_rail;
  /// Impulse of the rail on the extension's seats since the rail was laid [N s]
  /// (downward positive).
  double end_seat_impulse = 0.0;
  /// Each rail seat's largest force since the rail was laid [N] (every DEM step).
  std::vector<double> max_seat_force;
};

/// A point of the FE mesh located once (element, natural coordinates).

class TrackSimulation final : public Simulation {
 public:
  TrackSimulation(const Scenario& s, const SimulationContext& ctx)
      : s_(s),
        ctx_(ctx),
        particles_pvd_(ctx.out_dir / "particles.pvd"),
        chains_pvd_(ctx.out_dir / "force_chains.pvd"),
        fe_pvd_(ctx.out_dir / "substructure.pvd") {}

  // The stages in order (model_track.cpp).
  void prepare(ProgressLine& progress) override;
  /// As prepare() without the seating, whose results the checkpoint holds
  /// (section "seat"); a checkpoint without that section is seated anew.
  void prepare_to_resume(ProgressLine& progress, const Checkpoint& checkpoint) override;

  // The loaded stage (model_track_load.cpp).
  void advance_to(double t) override;
  [[nodiscard]] double time() const override { return newmark_->time() - t_load0_; }
  [[nodiscard]] double time_step() const override { return coupled_->fe_time_step(); }
  [[nodiscard]] std::vector<std::string> columns() const override;
  void sample(std::vector<double>& row) const override;
  void check_health() const override;
  void end_cycle(int) override;
  [[nodiscard]] double sphere_steps() const override;
  [[nodiscard]] std::string stage() const override { return "cyclic load"; }
  /// Settlement of observation point i since seating [m] (positive down).
  [[nodiscard]] double observation_settlement(std::size_t i) const;
  void check_bearing() const;
  /// Observation column name i: embankmentK / foundationK.
  [[nodiscard]] static std::string observation_name(std::size_t i) {
    return fmt::format("{}{}", i < 6 ? "embankment" : "foundation", i % 6 + 1);
  }
  void write_cycles_csv() const;

  /// The DEM engine (its step timings and statistics, for the job benchmark).
  [[nodiscard]] const g::Engine& engine() const { return engine_; }
  /// The coupled model (after prepare()).
  [[nodiscard]] const cp::CoupledModel& coupled_model() const { return *coupled_; }
  /// Index of the sleeper among the engine's boundaries (after prepare()); in
  /// a section, the middle one's.
  [[nodiscard]] int sleeper_boundary() const { return sleeper_index_; }
  /// True for a track section (section.sleepers > 1): sleepers under a rail.
  [[nodiscard]] bool is_section() const { return s_.section.sleepers > 1; }
  /// True for the symmetric half of a section (section.half).
  [[nodiscard]] bool half_section() const { return is_section() && s_.section.half; }
  /// The wheel load on the modelled rail [N]: a half section's rail carries half.
  [[nodiscard]] double rail_wheel_load() const {
    return (half_section() ? 0.5 : 1.0) * s_.load_parameters.train.wheel_load;
  }
  /// The section's rail (null for the slice; after prepare()).
  [[nodiscard]] const cp::RailOnSleepers* rail() const { return rail_.get(); }
  /// The loaded stage's wall time by part [s] (the summary's time split):
  /// the DEM and FE sides, then the DEM step's phases (step_timings.hpp),
  /// CPU times summed over the threads marked "thread-s".
  [[nodiscard]] std::vector<std::pair<std::string, double>> time_split() const;

  // Outputs (model_track_output.cpp).
  void write_frame(int frame) override;
  void summarize(RunSummary& sum) const override;

  // Checkpoint (model_track_checkpoint.cpp).
  void save(Checkpoint& ck) const override;
  void load(const Checkpoint& ck) override;
  void restore_frames(std::int64_t frames) override;

  // The bed's checks (model_track_bed.cpp).
  /// z of the undeformed FE surface under x [m]: the embankment top, its
  /// slopes, the foundation top beside them.
  [[nodiscard]] double surface_z(double x) const;

  /// Clumps whose centre lies outside the bed's region: the ballast
  /// trapezoid grown by the largest stone's bounding radius (a stone that
  /// rolled off a shoulder or was pushed out).
  [[nodiscard]] int stones_outside_bed() const;

  void check_stones_in_model() const;

 private:
  static constexpr double kG = 9.81;

  // The bed (model_track_bed.cpp).
  std::string cache_key(const std::string& what, const std::string& text) const;
  g::SieveGradation gradation() const { return track_gradation(s_); }
  void build_templates(ProgressLine&);
  g::BallastPackParams pack_params() const;
  [[nodiscard]] bool held_shoulders() const { return s_.ballast.shoulders == "held"; }
  [[nodiscard]] g::RestCriteria rest_criteria() const;
  /// Mean volume-equivalent stone diameter of the templates [m] (the rest test's d).
  [[nodiscard]] double mean_stone_diameter() const;
  g::PackRegion region() const;
  void pack(ProgressLine& progress);
  /// Every input that changes the bed, as text (the pour cache's key).
  [[nodiscard]] std::string pack_key() const;
  /// True for a section with cribs: its bed by granular::pack_crib_bed.
  [[nodiscard]] bool crib_bed() const { return is_section() && s_.section.cribs; }
  /// The section's bed with its cribs and the sleepers laid in it (cached).
  void pack_cribs(ProgressLine& progress);
  void note_unsettled_pour();
  /// The pour's progress line for granular's packers (their `progress`).
  static std::function<void(const g::PackProgress&)> pour_progress(ProgressLine& progress);
  /// The pour cache's parts: the clumps, and the bed's verdict and measures.
  void write_clumps(ByteWriter& w) const;
  void read_clumps(ByteReader& r);
  void write_bed_verdict(ByteWriter& w) const;
  void read_bed_verdict(ByteReader& r);
  /// The pour's floor: the embankment top's plane (boundary material 1).
  [[nodiscard]] std::shared_ptr<g::PlaneWall> embankment_top_floor() const;
  /// A fresh pour's verdict (at rest, its failures, coordination) and the
  /// bed's porosity [-] (the layer's under a crib bed).
  void take_bed_verdict(const g::BallastPackReport& rep, double porosity);

  // The substructure (model_track_fe.cpp).
  void build_fe(ProgressLine&);
  /// C = alpha M + beta K0 from [damping]: a ratio xi at f1 and f2
  /// (alpha = 2 xi w1 w2 / (w1 + w2), beta = 2 xi / (w1 + w2)), or given.
  [[nodiscard]] c::RayleighDamping rayleigh_damping() const;

  // The coupled model and the seating (model_track_seat.cpp).
  void build_coupled();
  /// Largest value of the load history over a cycle [N].
  [[nodiscard]] double peak_load() const;
  void seat(ProgressLine& progress);
  /// Steps the coupled model until the bed passes the rest test twice in a
  /// row (damped first where `damped`) or for `duration` [s]; true at rest,
  /// with its last measures in m and the fastest sleeper's speed in vs [m/s].
  bool come_to_rest(ProgressLine& progress, const char* stage, double duration, bool damped,
                    g::RestMeasures& m, double& vs);
  /// Two cycles of DF P on a section's sleepers: the extension's support
  /// stiffness end_support_k_ from the second rebound.
  void probe_support(ProgressLine& progress);
  /// One cycle of the probe [s]: on over a 0.05 s ramp, held, off, held.
  static constexpr double kProbeCycle = 0.2;
  /// The track modulus of the extension [N/m^2] (per rail of the whole
  /// track: the probe's with the pad, or load.train.track_modulus).
  [[nodiscard]] double extension_track_modulus() const;
  /// One free sleeper of the coupled model centred at (xc, yc), on the top
  /// of the spheres under its footprint (the slice's: across the whole
  /// slice); returns its boundary index.
  int add_sleeper(double xc, double yc, int material);

  // The track section's rail and wheels (model_track_rail.cpp).
  /// Lays the rail on the seated sleepers (pads unstretched) with the train's
  /// wheels, which reach the section from t_load0_ on.
  void lay_rail();
  /// The section's columns after the slice's: each sleeper's settlement and
  /// rail-seat force, the rail's deflection at the middle sleeper.
  void section_columns(std::vector<std::string>& c) const;
  void section_sample(std::vector<double>& row) const;
  /// Locates a section's grid of embankment-top points (under and between
  /// the sleepers, at each x of [observation]); zero_grid() takes their
  /// displacement at the end of the seating as their zero.
  void locate_grid();
  void zero_grid();
  /// After a rail step of dt [s]: the extension's ground follows the
  /// section's mean seat settlement while no wheel is within 3 / beta of the
  /// section's sleepers (its permanent part), and holds while one is (DESIGN.md
  /// §9); section.end_ground = "fixed" holds it at 0.
  void follow_end_ground(double dt);
  /// The rail's vertical momentum [kg m/s], downward positive.
  [[nodiscard]] double rail_momentum() const;
  /// rail_NNNNNN.csv: the rail's deflection line and the seat forces at a frame.
  void write_rail_frame(int frame) const;
  /// The middle sleeper's index among a section's sleepers (N / 2).
  [[nodiscard]] Eigen::Index sleeper_index_in_section() const { return s_.section.sleepers / 2; }
  /// The stages before the seating: templates, FE, pour (or its cache), coupling.
  void build_to_seating(ProgressLine& progress);

  // The loaded stage (model_track_load.cpp).
  void track_stress();

  const Scenario& s_;
  SimulationContext ctx_;
  c::PvdCollection particles_pvd_, chains_pvd_, fe_pvd_;
  g::TemplateLibrary library_;
  std::vector<g::PackedClump> clumps_;
  std::unique_ptr<c::Model> model_;
  std::unique_ptr<c::Newmark> newmark_;
  Eigen::VectorXd gravity_;
  std::vector<double> geo_szz_, ref_szz_, gauss_volume_, obs_zero_;
  std::string support_set_;
  /// The substructure's cross-section [m] (the stones-in-model check's surface).
  struct Section {
    double foundation_length = 0.0, foundation_height = 0.0;
    double embankment_bottom = 0.0, embankment_top = 0.0, embankment_height = 0.0;
  } section_;
  std::vector<Eigen::Vector3d> gauss_xyz_;
  std::vector<c::PointLocation> obs_;
  std::vector<c::PointLocation> grid_;  // a section's embankment-top grid
  std::vector<std::string> grid_names_;
  std::vector<double> grid_zero_;
  g::Engine engine_;
  std::shared_ptr<g::RigidWall> sleeper_;                // the slice's; a section's middle one
  std::vector<std::shared_ptr<g::RigidWall>> sleepers_;  // all of them, along y
  std::vector<int> sleeper_indices_;                     // their boundary indices in the engine
  std::vector<Eigen::Vector3d> crib_sleeper_centres_;    // where the crib bed laid them [m]
  std::vector<double> sleeper_z0s_;  // their heights at the end of the seating [m]
  /// The coupled DEM-FE model (after engine_ and newmark_: destroyed before them).
  std::unique_ptr<cp::CoupledModel> coupled_;
  /// The section's rail on the sleepers (after coupled_: it holds pads on them).
  std::unique_ptr<cp::RailOnSleepers> rail_;
  std::unique_ptr<cp::RailStepObserver> rail_observer_;  // steps rail_, then impulses_
  /// The wheels' positions along the rail at DEM time t [m] (lay_rail).
  std::vector<std::function<double(double)>> wheel_positions_;
  /// The extension's ground [m] and its rate [m/s] (follow_end_ground).
  double end_ground_ = 0.0, end_ground_rate_ = 0.0;
  /// The probe (probe_support): its load DF P [N] from probe_up_ [s]; the
  /// sleepers' support stiffness on loading and unloading [N/m]; the
  /// extension's support stiffness [N/m], 0: from load.train.track_modulus.
  double probe_force_ = 0.0, probe_up_ = 1e300;
  double probe_k_load_ = 0.0, probe_k_unload_ = 0.0, end_support_k_ = 0.0;
  /// A section's plastic zone at the end of the seating [m^3] (the probe's).
  double plastic_before_loading_ = 0.0;
  TrackImpulses impulses_;
  double t_load0_ = 0.0, sleeper_z0_ = 0.0, footprint_ = 1.0, pack_mass_ = 0.0;
  double sleeper_mass_ = 0.0, interface_impulse_z_ = 0.0;
  std::vector<double> clump_mass_;
  double load_work_bound_ = 0.0, emb_top_z_ = 0.0, mid_y_ = 0.0, gauss_band_ = 0.0;
  int emb_block_ = 1, sleeper_index_ = -1;
  double emb_top_area_ = 1.0, preload_ = 0.0, r_bound_ = 0.0, top_stress_zero_ = 0.0;
  double max_top_ = 0.0, seat_time_ = 0.0, seat_coordination_ = 0.0;
  bool bed_settled_ = false;
  double bed_porosity_ = 0.0, bed_coordination_ = 0.0;
  double crib_porosity_ = 0.0;  // a crib bed's, between the sleepers
  std::string bed_rest_failures_;
  g::RestMeasures seat_rest_;
  std::vector<std::vector<double>> per_cycle_obs_;
  std::int64_t steps_before_load_ = 0;
  std::vector<double> per_cycle_sleeper_, per_cycle_emb_, per_cycle_fdn_, frame_times_;
  std::vector<std::vector<double>> per_cycle_sleepers_;  // a section's, sleeper by sleeper
  double max_ballast_ = 0.0, max_emb_ = 0.0, max_fdn_ = 0.0;
  std::string notes_;
};

}  // namespace trackbed::app::detail
