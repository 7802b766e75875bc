// The track section's bed with its cribs (DESIGN.md §9): built by
// granular::pack_crib_bed as a track is built, the layer, the sleepers laid
// on it, the cribs poured around them; cached with the sleepers' places.
#include "dem_common.hpp"
#include "model_track.hpp"
#include "trackbed/app/output.hpp"
#include "trackbed/app/pack_cache.hpp"
#include "trackbed/app/run_control.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <trackbed/granular/crib_bed.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace trackbed::app::detail {

namespace {

std::string read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// What a stage of the section's pour made (`what`, e.g. "the layer under the
// sleepers"): read from its cache file `path` when `use` and the file is
// there, else made by `make` and written there for the next run.
template <class T, class Make, class Read, class Write>
T cached_stage(bool use, const std::filesystem::path& path, const std::string& what, Make&& make,
               Read&& read, Write&& write) {
  if (use && std::filesystem::exists(path)) {
    const std::string bytes = read_bytes(path);
    const std::string name = "the cached " + what + " " + path.string();  // outlives r
    ByteReader r(bytes, name);
    T made = read(r);
    spdlog::info("pour: {}, from the cache {}", what, path.string());
    return made;
  }
  T made = make();
  ByteWriter w;
  write(w, made);
  write_file_atomic(path, w.bytes());
  spdlog::info("pour: {}, cached in {}", what, path.string());
  return made;
}

}  // namespace

void TrackSimulation::pack_cribs(ProgressLine& progress) {
  const g::BallastPackParams pp = pack_params();
  g::CribBedSpec spec;
  spec.region = region();
  spec.layer_height = s_.geometry.ballast_height - s_.sleeper.height;
  const double L = s_.sleeper.length, W = s_.sleeper.width, H = s_.sleeper.height;
  const double xc = 0.5 * s_.geometry.foundation_length;
  const double sp = s_.load_parameters.train.sleeper_spacing;
  // A half section's sleepers end at the symmetry plane x = xc.
  const double x_max = half_section() ? xc : xc + 0.5 * L;
  for (int j = 0; j < s_.section.sleepers; ++j)
    spec.sleepers.push_back({xc - 0.5 * L, x_max, (j + 0.5) * sp, W, H});
  spec.sleeper_material = dem_material(s_.material(s_.sleeper.material));
  const g::Material& sm = spec.sleeper_material;
  std::ostringstream key;
  key.precision(17);
  key << pack_key() << " cribs " << spec.layer_height << ' ' << s_.section.sleepers << ' ' << sp
      << ' ' << L << ' ' << W << ' ' << H << ' ' << sm.density << ' ' << sm.youngs_modulus << ' '
      << sm.poisson_ratio << ' ' << sm.friction << ' ' << sm.restitution << " crib-3";
  const auto path = ctx_.cache_dir / (cache_key("cribs", key.str()) + ".bin");
  if (s_.ballast.cache && std::filesystem::exists(path)) {
    const std::string bytes = read_bytes(path);
    ByteReader r(bytes);
    read_clumps(r);
    crib_sleeper_centres_.resize(r.get<std::uint64_t>());
    for (auto& c : crib_sleeper_centres_)
      for (int k = 0; k < 3; ++k) c[k] = r.get<double>();
    read_bed_verdict(r);
    crib_porosity_ = r.get<double>();
    spdlog::info(
        "stage pour and settle: {} clumps and {} sleepers from the cache {} (layer porosity "
        "{:.3f}, cribs {:.3f}{})",
        clumps_.size(), crib_sleeper_centres_.size(), path.string(), bed_porosity_, crib_porosity_,
        bed_settled_ ? "" : "; the bed had not come to rest: " + bed_rest_failures_);
    note_unsettled_pour();
    return;
  }
  spdlog::info(
      "stage pour and settle: the layer under the sleepers ({:.3g} m), the {} sleepers laid on "
      "it, the cribs poured around them (this is cached)",
      spec.layer_height, s_.section.sleepers);
  g::BallastPackParams watched = pp;
  watched.progress = pour_progress(progress);
  // The layer is cached on its own (the section's takes half an hour): a crib
  // stage stopped or failed then starts from it. Its key: the bed's inputs
  // less the sleepers (pack_key) and the layer's height.
  std::ostringstream layer_key;
  layer_key.precision(17);
  layer_key << pack_key() << " crib layer " << spec.layer_height << " layer-2";
  const auto layer_path = ctx_.cache_dir / (cache_key("crib-layer", layer_key.str()) + ".bin");
  const auto floor = embankment_top_floor();
  const auto layer = cached_stage<g::BallastPack>(
      s_.ballast.cache, layer_path, "layer under the sleepers",
      [&] { return g::pack_crib_layer(library_, gradation(), spec, floor, watched); },
      [&](ByteReader& r) { return read_ballast_pack(r, library_, pp.stone.density); },
      write_ballast_pack);
  // The cribs poured and stiffened, cached too: the settle that follows is
  // rebuilt from the stones' positions alone, so a run stopped in it (or one
  // that studies it) restarts it bit for bit, without the hour before it.
  const auto pour_path =
      ctx_.cache_dir / (cache_key("crib-pour", key.str() + " crib-pour-1") + ".bin");
  const auto pour = cached_stage<g::CribPour>(
      s_.ballast.cache, pour_path, "cribs poured on the layer",
      [&] { return g::pour_cribs_on(layer, library_, gradation(), spec, floor, watched); },
      [&](ByteReader& r) { return read_crib_pour(r, library_, pp.stone.density); },
      write_crib_pour);
  const g::CribBed bed = g::settle_cribs(pour, library_, gradation(), spec, floor, watched);
  progress.finish();
  clumps_ = bed.clumps;
  crib_sleeper_centres_ = bed.sleeper_centres;
  const auto& rep = bed.report;
  take_bed_verdict(rep, bed.layer_porosity);
  crib_porosity_ = bed.crib_porosity;
  spdlog::info(
      "packed: {} clumps ({} poured into the cribs), {} spheres, {:.1f} kg; porosity of the "
      "layer {:.3f}, of the cribs {:.3f}; coordination {:.2f}, at rest {}",
      rep.clumps, bed.crib_poured, rep.spheres, rep.mass, bed.layer_porosity, bed.crib_porosity,
      rep.coordination_number, rep.settled ? "yes" : "no (" + rep.rest_failures + ")");
  note_unsettled_pour();
  ByteWriter w;
  write_clumps(w);
  w.put<std::uint64_t>(crib_sleeper_centres_.size());
  for (const auto& c : crib_sleeper_centres_)
    for (int k = 0; k < 3; ++k) w.put<double>(c[k]);
  write_bed_verdict(w);
  w.put(crib_porosity_);
  write_file_atomic(path, w.bytes());
}

}  // namespace trackbed::app::detail
