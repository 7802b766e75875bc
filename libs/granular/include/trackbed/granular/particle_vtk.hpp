#pragma once
/// \file
/// ParaView output of a DEM bed: the spheres as VTK PolyData vertices with chosen
/// point fields, and the contact network as force chains (line cells with the cell
/// field "force"), each a binary .vtp file (raw appended data, UInt64 headers; see
/// trackbed/core/vtk_appended.hpp).
///
/// Every file is written atomically (core::write_file_atomically): a temporary
/// `path`.tmp, then a rename; a failed write (full disk, no permission, a folder in
/// the way) throws core::FileWriteError (a std::runtime_error) naming the file and
/// the system's reason, and the earlier file stays as it was. For a time series,
/// list the files in a .pvd collection (the app uses continuum::PvdCollection).

#include "trackbed/granular/engine.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace trackbed::granular {

/// The spheres of a particle file and their point fields. Every non-empty field has
/// one entry per position (std::invalid_argument otherwise); an empty one is left
/// out of the file.
struct ParticleFrame {
  std::span<const Eigen::Vector3d> position;  ///< sphere centres [m]
  std::span<const double> radius;             ///< radii [m] (point field "radius")
  std::span<const std::int32_t> clump;        ///< clump index per sphere (field "clump")
  std::span<const Eigen::Vector3d> velocity;  ///< centre velocities [m/s] (field "velocity")
  std::span<const Eigen::Vector3d> force;     ///< total contact force on the sphere [N] ("force")
};

/// Writes the spheres of `frame` as PolyData points, each also a vertex cell, with
/// its point fields in the order radius, clump, velocity, force.
void write_particles_vtp(const std::filesystem::path& path, const ParticleFrame& frame);

/// A force-chain segment: between two sphere centres, or from a sphere's centre to
/// its contact point on a boundary.
struct ChainSegment {
  Eigen::Vector3d a;   ///< first end: the centre of the contact's sphere_a [m]
  Eigen::Vector3d b;   ///< second end: sphere_b's centre or the boundary contact point [m]
  double force = 0.0;  ///< normal force magnitude |f . n| [N] (>= 0)
};

/// Writes `chains` as PolyData line cells (two points each) with the cell field
/// "force" [N]; an empty list gives a valid file without cells.
void write_force_chains_vtp(const std::filesystem::path& path,
                            std::span<const ChainSegment> chains);

/// Which of an engine's sphere fields write_particles_vtp(path, engine, ...) writes
/// beside the positions (the defaults: all).
struct ParticleFields {
  bool radius = true;    ///< radius [m]
  bool clump = true;     ///< clump index
  bool velocity = true;  ///< centre velocity [m/s]
  bool force = true;     ///< total contact force on the sphere [N] (from the contacts)
};

/// Total contact force on each sphere [N] (sphere_count() entries): the sum of the
/// forces of the `contacts` it takes part in, +f on sphere_a, -f on sphere_b
/// (boundary contacts act on sphere_a alone). Summed in the contacts' order.
[[nodiscard]] std::vector<Eigen::Vector3d> sphere_contact_forces(
    const Engine& engine, std::span<const ContactRecord> contacts);

/// The force chains of `contacts` (the engine's contacts(), in their order): one
/// segment for each contact whose normal force |f . n| is at least
/// `force_threshold` [N] (0: every contact); a boundary contact's segment ends at
/// its contact point.
[[nodiscard]] std::vector<ChainSegment> force_chains(const Engine& engine,
                                                     std::span<const ContactRecord> contacts,
                                                     double force_threshold);

/// Writes the engine's spheres (current positions) with the chosen `fields`; the
/// force field is summed from `contacts` (the engine's contacts(): pass them when
/// they are at hand for the force chains too).
void write_particles_vtp(const std::filesystem::path& path, const Engine& engine,
                         const ParticleFields& fields, std::span<const ContactRecord> contacts);

/// As above, taking the contacts of the engine's last force pass when the force
/// field is asked for.
void write_particles_vtp(const std::filesystem::path& path, const Engine& engine,
                         const ParticleFields& fields = {});

/// Writes the force chains of `contacts` (the engine's contacts()) with normal force
/// of at least `force_threshold` [N].
void write_force_chains_vtp(const std::filesystem::path& path, const Engine& engine,
                            std::span<const ContactRecord> contacts, double force_threshold);

/// As above, with the contacts of the engine's last force pass.
void write_force_chains_vtp(const std::filesystem::path& path, const Engine& engine,
                            double force_threshold = 0.0);

}  // namespace trackbed::granular
