#pragma once
/// \file
/// A track section's ballast bed with its cribs (issue 21; DESIGN.md §9,
/// "Geometry"), made as a track is built:
///  1. the layer under the sleepers: pack_ballast on the region cut at the
///     sleepers' bottom level (the same params: pour friction, shoulders,
///     rest test);
///  2. the sleepers laid on it as fixed rigid boxes, each lowered until it
///     touches the highest sphere under its footprint;
///  3. the cribs and the shoulder above poured around them: new clumps
///     placed without overlap above the layer (never inside a sleeper),
///     poured and settled with the sleepers fixed and the layer's clumps
///     free, at the pour friction, then at the stone's own (held shoulders
///     are, while they pour, their planes up to the top level and vertical
///     above it, so that the loose pour stands in a column as pack_ballast's
///     pour box does rather than in the wedge the overhanging planes leave);
///  4. the clumps whose centre lies above the top level (the profile's top:
///     the sleepers' top) or outside the profile removed, and those lying on a
///     sleeper (the centre over its footprint, above its middle) or held
///     shoulders' planes would cut above the top level, and the bed settled
///     again to the rest test (rest.hpp), against the shoulders' planes.
/// The caller then frees the sleepers and seats them (DESIGN.md §6.5).
///
/// The section's ends (the region's y faces) are rollers: frictionless plane
/// walls. The profile may be a half trapezoid whose vertical edge at x_max is
/// the track's centre line (PackRegion::symmetry_x_max): a frictionless wall.
/// Its sloping edges are held shoulders (Shoulders::Held) or free, as in
/// pack_ballast.
///
/// Engine materials of steps 3-4: 0 the stone, 1 the boundary material (the
/// floor may use it, held shoulders do), 2 the stone without friction (the
/// rollers and the symmetry plane: a mirror of the bed, as the loaded stage's
/// rollers are), 3 the sleepers'.

#include <Eigen/Core>

#include <memory>
#include <vector>

#include "trackbed/granular/ballast_pack.hpp"
#include "trackbed/granular/boundary.hpp"
#include "trackbed/granular/clump_template.hpp"
#include "trackbed/granular/gradation.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/template_library.hpp"

namespace trackbed::granular {

/// A sleeper as the bed sees it: an axis-aligned box.
struct SleeperBlock {
  double x_min = 0.0;     ///< its end across the track (smaller x) [m]
  double x_max = 0.0;     ///< its other end [m], > x_min (a half-track's: the centre line)
  double y_centre = 0.0;  ///< its centre along the track [m]
  double width = 0.0;     ///< along y [m], > 0
  double height = 0.0;    ///< [m], > 0
};

/// The concrete of scenarios/quick_track.toml's [materials.sleeper]: the
/// sleepers' default contact material.
[[nodiscard]] inline Material concrete_sleeper_material() {
  Material m;
  m.density = 2400.0;
  m.youngs_modulus = 3.0e10;
  m.poisson_ratio = 0.2;
  m.friction = 0.5;
  m.restitution = 0.5;
  return m;
}

/// What to build.
struct CribBedSpec {
  /// The whole bed's prism: its profile's top is the sleepers' top level (the
  /// cribs' top), its y range the section. Its y faces are always rollers
  /// (periodic_y must be false; roller_y is implied); periodic_x is refused.
  PackRegion region;
  /// The ballast under the sleepers [m]: from the region's floor (its lowest z)
  /// to the sleepers' bottom; in (0, the region's height). The layer is the
  /// region cut there (its clumps' centres below the cut), so its highest
  /// stones, on which the sleepers are laid, stand up to half a stone above
  /// it (0.2-0.4 mean stone diameters in tests/granular/crib_bed_test.cpp):
  /// give the profile's top as that plus the sleepers' height (a sleeper whose
  /// top misses the top level by more than a mean stone diameter is warned
  /// about).
  double layer_height = 0.0;
  /// The sleepers, inside the region, not overlapping one another.
  std::vector<SleeperBlock> sleepers;
  /// The sleepers' contact material (engine material 3) [SI as Material].
  Material sleeper_material = concrete_sleeper_material();
};

/// The bed built.
struct CribBed {
  std::vector<ClumpTemplate> templates;  ///< engine templates (library order, stone density)
  std::vector<double> template_sieve;    ///< sieve size of each template [m]
  std::vector<PackedClump> clumps;       ///< the settled clumps, layer and cribs
  /// Each sleeper's centre as placed (spec order) [m]: x and y of its box, z
  /// its bottom (the highest sphere under it at step 2) plus half its height.
  std::vector<Eigen::Vector3d> sleeper_centres;
  /// pack_ballast's report on the layer under the sleepers (step 1).
  BallastPackReport layer;
  /// The whole bed at the end of step 4, as pack_ballast reports a bed, with:
  /// porosity = layer_porosity; profile_porosity over the profile's volume
  /// less the sleepers' inside it; poured_clumps = the layer's poured clumps
  /// plus crib_poured; simulated_time and steps of all phases, layer included;
  /// phases_not_at_rest naming the layer's phases too.
  BallastPackReport report;
  /// Clumps placed above the layer for the cribs and the shoulder (step 3) [-].
  int crib_poured = 0;
  /// 1 - solid volume / volume of the cribs: the boxes between sleepers
  /// adjacent along y whose x ranges overlap, over their common x range, from
  /// the higher of their bottoms to half a mean stone diameter below the lower
  /// of their tops and the top level (the trimmed surface's roughness left
  /// out; 0 with no such pair) [-]. Walls included: a crib is a few stones
  /// wide, too narrow for a core one stone away from its faces.
  double crib_porosity = 0.0;
  /// The same measure of the layer under the sleepers: the box over the
  /// sleepers' common x range and the section's y range, from the floor to the
  /// lowest sleeper bottom (0 if the sleepers share no x range) [-].
  double layer_porosity = 0.0;
};

/// Builds the bed of `spec` on `floor` (a boundary of engine material 0 or 1,
/// as pack_ballast's) with stones of `library` under `params` (the pour
/// friction, shoulders, rest test, seed and threads of pack_ballast; its
/// vibration compacts the layer alone). `target` gives the sieves of the
/// achieved gradation. Deterministic for a given seed and thread count.
/// Throws std::invalid_argument naming the parameter, its value and the fix
/// for a bad region, a layer_height not in (0, the region's height), a
/// sleeper that is degenerate, outside the region or overlapping another, or
/// an empty library.
CribBed pack_crib_bed(const TemplateLibrary& library, const SieveGradation& target,
                      const CribBedSpec& spec, std::shared_ptr<Boundary> floor,
                      const BallastPackParams& params);

/// Step 1 alone: the layer under the sleepers, pack_ballast on
/// region_below(spec.region, the layer's top). With pack_cribs_on the two
/// halves of pack_crib_bed, for a caller that keeps the layer (the app caches
/// it, so that a crib stage stopped or failed does not pour it again). Throws
/// as pack_crib_bed does.
BallastPack pack_crib_layer(const TemplateLibrary& library, const SieveGradation& target,
                            const CribBedSpec& spec, std::shared_ptr<Boundary> floor,
                            const BallastPackParams& params);

/// Steps 2-4 on `layer`, which pack_crib_layer made from the same library,
/// spec, floor and params: pack_crib_bed's result, bit for bit (it is
/// settle_cribs of pour_cribs_on). Throws as
/// pack_crib_bed does, and std::invalid_argument for a layer with no clumps or
/// with other templates than the library's (a layer from other inputs).
CribBed pack_cribs_on(const BallastPack& layer, const TemplateLibrary& library,
                      const SieveGradation& target, const CribBedSpec& spec,
                      std::shared_ptr<Boundary> floor, const BallastPackParams& params);

/// The cribs poured on a layer and, with BallastPackParams::pour_youngs_modulus,
/// stiffened to the stones' own modulus: pack_cribs_on's steps 2 and 3 up to the
/// settle at the stones' own friction. A cache point: settle_cribs builds its
/// engines from these positions alone, so it finishes the same bed, bit for
/// bit, from a CribPour kept by a caller (the app caches it: on the full
/// section the steps before it take an hour, the settle after it is where a
/// bed that will not come to rest is studied).
struct CribPour {
  /// The bed so far: templates, template_sieve, layer, sleeper_centres and
  /// crib_poured as in the finished bed; clumps the stones as the pour (and
  /// its stiffening) left them, layer and cribs; report's simulated_time,
  /// steps, pour_time_step, phases_not_at_rest and rest_failures so far.
  CribBed bed;
  /// The highest sphere top at step 3's placement [m]: the pour's walls reach
  /// 1 m above it.
  double top = 0.0;
  /// The step the settle continues with [s]; 0: estimated anew at the stones'
  /// own stiffness (after a softened pour).
  double time_step = 0.0;
  /// The clumps step 3 sought to place (bed.crib_poured of them found room) [-].
  int crib_sought = 0;
  /// The sleepers' volume inside the region's profile [m^3] (the profile
  /// porosity's denominator leaves it out).
  double sleeper_volume = 0.0;
};

/// Steps 2 and 3 on `layer` (as pack_cribs_on): the sleepers laid, the cribs
/// poured and stiffened; settle_cribs finishes the bed. Throws as
/// pack_cribs_on does.
CribPour pour_cribs_on(const BallastPack& layer, const TemplateLibrary& library,
                       const SieveGradation& target, const CribBedSpec& spec,
                       std::shared_ptr<Boundary> floor, const BallastPackParams& params);

/// The rest of step 3 and step 4 on `pour`, which pour_cribs_on made from the
/// same library, spec, floor and params: the settle at the stones' own
/// friction, the trim, the final settle and the report; pack_cribs_on's
/// result, bit for bit. Throws as pack_cribs_on does, and
/// std::invalid_argument for a pour with other templates than the library's
/// or with another number of sleepers than `spec`.
CribBed settle_cribs(const CribPour& pour, const TemplateLibrary& library,
                     const SieveGradation& target, const CribBedSpec& spec,
                     std::shared_ptr<Boundary> floor, const BallastPackParams& params);

/// The part of `region` at or below z = `z` [m] (its profile clipped by the
/// horizontal line; the y range and flags kept): the layer's region of step 1.
/// Throws std::invalid_argument unless z lies strictly between the region's
/// lowest and highest z.
PackRegion region_below(const PackRegion& region, double z);

}  // namespace trackbed::granular
