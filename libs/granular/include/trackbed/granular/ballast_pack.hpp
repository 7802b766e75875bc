#pragma once
/// \file
/// A packed ballast layer (issue 5 item 6): randomly oriented clumps from a
/// template library are placed without overlap above a region, poured under
/// gravity onto a supplied boundary at low inter-stone friction, settled, the
/// friction restored, trimmed to the target profile and settled again
/// (DESIGN.md §6, "Bed"), as DEM studies of ballast prepare their beds.
///
/// The region is a prism: a convex polygon in the x-z plane (the reference
/// trapezoid of DESIGN.md §6, or a rectangle) extruded over [y_min, y_max].
/// y (and optionally x) are periodic; otherwise plane walls close the pour box.
///
/// Settling criterion: the rest test of rest.hpp (kinetic energy against
/// M g d, d the mean volume-equivalent stone diameter; unbalanced-force ratio;
/// fastest clump; support reaction = weight), passed twice in a row
/// `rest.interval` apart, once the top layer has had time to fall.
///
/// Shoulders: with Shoulders::Held the bed poured in the box is trimmed to the
/// clumps wholly inside the profile's sloping sides (trim_inside_sides), which
/// then become frictional plane walls (side_walls()); it settles against them
/// first at the pour's low friction, so that the stones fill the gaps the trim
/// left along the walls, then at its own. The caller keeps the same walls
/// when it loads the bed.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "trackbed/granular/boundary.hpp"
#include "trackbed/granular/clump_template.hpp"
#include "trackbed/granular/gradation.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/rest.hpp"
#include "trackbed/granular/template_library.hpp"
#include "trackbed/granular/walls.hpp"

namespace trackbed::granular {

/// The prism to fill.
struct PackRegion {
  /// Convex polygon (x, z) [m], counter-clockwise; its lowest z is the floor level.
  std::vector<Eigen::Vector2d> profile;
  double y_min = 0.0;       ///< [m]
  double y_max = 0.23;      ///< [m]
  bool periodic_y = true;   ///< periodic y-sides (else plane walls)
  bool periodic_x = false;  ///< periodic x-sides (a box with no x-walls; tests)
  /// The profile's vertical edge at its largest x is a symmetry plane (a
  /// half-track's centre line, DESIGN.md §9): a frictionless wall throughout
  /// (the pour box's x-max side, and the trimmed bed's), neither a held
  /// shoulder (side_walls) nor trimmed against (trim_inside_sides); see
  /// symmetry_wall(). false (default): every non-horizontal edge is a shoulder.
  bool symmetry_x_max = false;
  /// Walled y-sides are rollers: frictionless walls, as a track section's ends
  /// (DESIGN.md §9). false (default): walls of BallastPackParams::boundary_material.
  bool roller_y = false;

  /// The reference ballast trapezoid of DESIGN.md §6: bottom 2.0 m from x0,
  /// top 1.5 m centred, height 0.3 m above z0, slice [y0, y0 + 0.23].
  static PackRegion reference_slice(double x0 = 0.0, double z0 = 0.0, double y0 = 0.0);
  /// A trapezoid: bottom width, top width (centred), height [m].
  static PackRegion trapezoid(double x0, double z0, double bottom, double top, double height,
                              double y0, double width);
  /// A box [lo, hi] [m].
  static PackRegion box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

  /// Profile area [m^2] times width [m] [m^3].
  [[nodiscard]] double volume() const;
  /// True if (x, z) lies inside the profile.
  [[nodiscard]] bool contains_xz(double x, double z) const;
  /// Throws std::invalid_argument if the profile is not a convex CCW polygon,
  /// y_max <= y_min, or symmetry_x_max is set without a vertical edge at the
  /// largest x (or with periodic_x).
  void validate() const;
};

/// How the sloping sides (shoulders) of a trimmed bed are held.
enum class Shoulders {
  Free,  ///< no side walls: the shoulders find their own slope
  Held,  ///< frictional plane walls along the profile's sloping sides
};

/// Where pack_ballast is, reported after each rest check (every
/// `rest.interval` of simulated time) and each vibration period.
struct PackProgress {
  /// "pour", "vibration", "settle against the walls", "stiffen" or "final settle"
  std::string phase;
  int phase_index = 1;  ///< 1-based index of the phase [-]
  int phase_count = 1;  ///< phases this pack runs [-]
  /// Simulated time since the pack began, over all phases so far [s].
  double time = 0.0;
  /// The latest simulated time at which the pack can end [s]: this phase's
  /// limit (max_settle_time, or vibration_time + max_settle_time) and
  /// max_settle_time for each phase after it, each plus one rest.interval
  /// (a phase checks its limit once per interval). A phase ends earlier once
  /// the rest test holds, so this bounds the pack's end; it does not predict it.
  double time_bound = 0.0;
  std::int64_t steps = 0;   ///< DEM steps since the pack began [-]
  std::size_t spheres = 0;  ///< spheres in this phase's engine [-]
  /// The rest measures that still fail (RestMeasures::failures), "" once the
  /// test holds, or why it is not tested yet (the stones are still falling).
  std::string rest;
};

/// Controls of the packing process.
struct BallastPackParams {
  Material stone;                ///< ballast material (engine index 0)
  Material boundary_material;    ///< material index 1, for the supplied boundary and walls
  double porosity_guess = 0.42;  ///< to size the number of clumps poured [-]
  double overfill = 1.2;         ///< poured bed height / profile height [-] (trimmed after)
  double local_damping = 0.3;    ///< Cundall damping during the quasi-static pour [-]
  /// The rest test every settle phase must pass twice in a row (rest.hpp);
  /// `rest.interval` [s] is also the time between checks.
  RestCriteria rest;
  /// Give up settling after this simulated time [s]; the phases at
  /// pour_youngs_modulus get sqrt(E / pour E) times as long (as many steps).
  double max_settle_time = 4.0;
  double time_step_fraction = 0.2;  ///< alpha of eq. (8) [-]
  std::uint64_t seed = 1;           ///< placement and orientation seed
  int threads = 0;                  ///< OpenMP threads for the engine (0 = all)
  /// Trim to the profile and settle again (false: keep the poured box as is).
  bool trim = true;
  /// Inter-stone (material 0) friction coefficient during the pour, the first
  /// settle and the vibration [-]; the stone's own friction is restored for
  /// the final settle. Low friction lets the stones find a dense packing
  /// (DESIGN.md §6). < 0 (default): the stone's own friction throughout.
  double pour_friction = -1.0;
  /// How the trimmed bed's sloping sides are held (file comment).
  Shoulders shoulders = Shoulders::Free;
  /// Optional vibration compaction after the first settle, before trimming:
  /// the container (floor and walls) shaken vertically at `vibration_frequency`
  /// with peak acceleration `vibration_acceleration` x 9.81 m/s^2 for
  /// `vibration_time` s, applied exactly as the inertial pseudo-force
  /// -m a_container(t) on every clump in the container's frame (so the
  /// boundaries stay put). 0 s (default) = no vibration.
  double vibration_time = 0.0;
  double vibration_frequency = 35.0;    ///< [Hz] (ballast stabilisers run at ~30-35 Hz)
  double vibration_acceleration = 0.8;  ///< peak acceleration / g [-]
  /// Two-stiffness pour: if > 0, the pour, first settle and vibration use this
  /// Young's modulus [Pa] for the stone and the boundary material scaled by
  /// the same factor (eq. (7): a sqrt(E / pour E) larger time step); the
  /// final settle (after trimming, or of the untrimmed bed) then runs at the
  /// real stiffness, so the reported state is in equilibrium with `stone`.
  /// 0 (default): the real stiffness throughout.
  double pour_youngs_modulus = 0.0;
  /// Two-stiffness pour only: the simulated time [s] (> 0) over which the soft
  /// stones (and the boundaries softened with them) are stiffened to their own
  /// modulus, geometrically and at the pour's friction, once the soft phases
  /// have settled (DESIGN.md §6.5). A jump by the factor E / pour E at once
  /// releases about that many times the bed's elastic energy (at a given
  /// overlap the Hertz force scales with E) and leaves the stones bouncing
  /// for seconds of the real stiffness' short steps.
  double pour_stiffening_time = 0.1;
  /// Called with the pack's progress (PackProgress); empty (default): not
  /// called. Runs on the calling thread between engine steps.
  std::function<void(const PackProgress&)> progress;
};

/// One clump of the packed layer.
struct PackedClump {
  int template_id = 0;                                              ///< into BallastPack::templates
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               ///< centre of mass [m]
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< principal -> world
};

/// Measured properties of the packed layer.
struct BallastPackReport {
  int clumps = 0;     ///< clumps in the final layer [-]
  int spheres = 0;    ///< spheres in the final layer [-]
  double mass = 0.0;  ///< total mass [kg]
  /// Core porosity: 1 - solid volume / box volume in the core of the bed, from
  /// one mean stone diameter above the floor to one below the highest clump
  /// centre, over the profile's top width, and one diameter away from walled
  /// (non-periodic) y-sides [-]. Compacted ballast: about 0.38-0.42.
  double porosity = 0.0;
  /// 1 - solid volume inside the profile / profile volume [-].
  double profile_porosity = 0.0;
  double coordination_number = 0.0;    ///< mean contacts per clump (engine definition) [-]
  std::vector<double> sieve;           ///< sieves of the achieved curve [m]
  std::vector<double> passing;         ///< achieved mass fraction passing [-]
  std::vector<double> target_passing;  ///< target curve at the same sieves [-]
  Eigen::Vector3d floor_reaction = Eigen::Vector3d::Zero();  ///< force on the supplied boundary [N]
  double weight = 0.0;                                       ///< M |g| [N]
  double max_overlap_ratio = 0.0;  ///< max sphere-sphere overlap / smaller radius [-]
  int poured_clumps = 0;           ///< clumps poured before trimming [-]
  /// The rest test held (twice in a row) at the end of the last settle phase:
  /// the bed returned is at rest.
  bool settled = false;
  RestMeasures rest;  ///< the rest measures at the end [-, m/s, N]
  /// The measures that failed the rest test at the end of the last phase, if
  /// it did not settle ("" if it did).
  std::string rest_failures;
  /// Earlier phases ("pour", "vibration", "settle against the walls") that
  /// ended at max_settle_time
  /// without passing the test ("" if none): recorded, not a failure.
  std::string phases_not_at_rest;
  double porosity_before_vibration = 0.0;  ///< interior-slab porosity before vibration [-]
  double simulated_time = 0.0;             ///< total simulated time [s]
  std::int64_t steps = 0;                  ///< total DEM steps [-]
  double time_step = 0.0;                  ///< DEM time step of the final settle [s]
  double pour_time_step = 0.0;             ///< DEM time step of the pour [s]
};

/// The result: templates, clumps and the report.
struct BallastPack {
  std::vector<ClumpTemplate> templates;  ///< engine templates (library order)
  std::vector<double> template_sieve;    ///< sieve size of each template [m]
  std::vector<PackedClump> clumps;       ///< the settled clumps
  BallastPackReport report;              ///< measurements
};

/// Packs `region` with stones of `library` onto `floor` (a boundary using
/// material index 0 or 1 of the engine: 0 = params.stone, 1 =
/// params.boundary_material), under gravity -9.81 z. `target` gives the
/// sieves of the achieved gradation curve. A region with roller_y or
/// symmetry_x_max adds engine material 2: the stone without friction, of
/// which its rollers and symmetry plane are made (a mirror of the bed: a
/// stone against it meets its own stiffness, as under load). Throws
/// std::invalid_argument for an empty library or a bad region/params.
BallastPack pack_ballast(const TemplateLibrary& library, const SieveGradation& target,
                         const PackRegion& region, std::shared_ptr<Boundary> floor,
                         const BallastPackParams& params);

/// The trimming step of pack_ballast: the clumps whose centre of mass lies
/// inside the region's x-z profile (contains_xz), in their input order. y is
/// not tested (the slice spans the region's width, periodic or walled).
std::vector<PackedClump> trim_to_profile(std::span<const PackedClump> clumps,
                                         const PackRegion& region);

/// The plane walls along the region's sloping (non-horizontal) sides, normals
/// inwards, made of `material`: what Shoulders::Held puts there. For the
/// reference trapezoid, the two 50-degree shoulders; for a box, its x-sides.
/// The symmetry plane of a region with symmetry_x_max is not among them
/// (symmetry_wall).
std::vector<std::shared_ptr<PlaneWall>> side_walls(const PackRegion& region, int material);

/// The frictionless plane wall on the region's symmetry plane (its vertical
/// edge at the largest x, PackRegion::symmetry_x_max), normal -x (inwards),
/// named "symmetry plane", made of `material` (a material of zero friction);
/// nullptr if the region has no symmetry plane.
std::shared_ptr<PlaneWall> symmetry_wall(const PackRegion& region, int material);

/// The trimming step with Shoulders::Held: the clumps whose centre of mass
/// lies inside the profile and whose every sphere lies wholly inside the
/// sloping sides' half-spaces (so that none overlaps a side wall), in input
/// order; `templates` are the engine templates the clumps refer to.
std::vector<PackedClump> trim_inside_sides(std::span<const PackedClump> clumps,
                                           std::span<const ClumpTemplate> templates,
                                           const PackRegion& region);

/// Solid volume [m^3] of the union of spheres (overlaps counted once)
/// inside the box [lo, hi], by column integration with column size h [m]
/// (exact along z, midpoint in x, y). Spheres sticking out of a periodic side
/// (periodic_x / periodic_y, period hi - lo) count with their images.
double solid_volume_in_box(std::span<const Eigen::Vector3d> centres, std::span<const double> radii,
                           const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double h,
                           bool periodic_x = false, bool periodic_y = false);

/// Solid volume [m^3] of the union of spheres inside the region's prism,
/// column size h [m] (periodic sides as in the region).
double solid_volume_in_region(std::span<const Eigen::Vector3d> centres,
                              std::span<const double> radii, const PackRegion& region, double h);

}  // namespace trackbed::granular
