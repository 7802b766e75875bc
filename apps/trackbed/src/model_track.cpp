// The coupled track model (model_track.hpp): its stages in order, and its factory.
#include "model_track.hpp"

#include "model_kinds.hpp"
#include "trackbed/app/load_rule.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace trackbed::app::detail {

void TrackSimulation::prepare(ProgressLine& progress) {
  build_to_seating(progress);
  seat(progress);
}

void TrackSimulation::prepare_to_resume(ProgressLine& progress, const Checkpoint& checkpoint) {
  if (!checkpoint.sections.contains("seat")) {
    prepare(progress);
    return;
  }
  build_to_seating(progress);
  // load() restores the seating's results and the state it left; the loaded
  // stage is undamped and its time split starts there, as after seat().
  engine_.set_local_damping(0.0);
  coupled_->reset_wall_times();
  spdlog::info("stage seat sleeper: the checkpoint's (a resume does not seat again)");
}

void TrackSimulation::build_to_seating(ProgressLine& progress) {
  if (s_.slice_load) spdlog::info("{}", s_.slice_load->describe());
  const BearingCheck bc = track_bearing_check(s_);
  if (bc.ratio() > 1.0) {
    spdlog::warn("{}", bc.describe());
    notes_ += fmt::format("the peak load is {:.2f} x the embankment's estimated bearing capacity; ",
                          bc.ratio());
  }
  build_templates(progress);
  build_fe(progress);
  pack(progress);
  build_coupled();
}

std::unique_ptr<Simulation> make_track_simulation(const Scenario& s, const SimulationContext& ctx) {
  return std::make_unique<TrackSimulation>(s, ctx);
}

}  // namespace trackbed::app::detail
