#include "trackbed/granular/particle_vtk.hpp"

#include "trackbed/core/atomic_file.hpp"
#include "trackbed/core/vtk_appended.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <string_view>

namespace trackbed::granular {

namespace {

/// Writes a PolyData file: its Piece element `piece` (the XML that references
/// `data`), then the appended block.
void write_polydata(const std::filesystem::path& path, const std::string& piece,
                    const core::VtkAppendedData& data) {
  std::string xml = core::vtk_file_start("PolyData");
  xml += "<PolyData>\n";
  xml += piece;
  xml += "</PolyData>\n<AppendedData encoding=\"raw\">\n_";
  core::write_file_atomically(path, {xml, data.bytes(), "\n</AppendedData>\n</VTKFile>\n"});
}

/// The first double of a span of 3-vectors (null for an empty one): Eigen's
/// Vector3d is three packed doubles, so the span is 3 n contiguous values.
const double* values(std::span<const Eigen::Vector3d> v) {
  return v.empty() ? nullptr : v[0].data();
}

}  // namespace

void write_particles_vtp(const std::filesystem::path& path, const ParticleFrame& f) {
  const std::size_t n = f.position.size();
  auto check = [&](std::size_t m, const char* what) {
    if (m != 0 && m != n) {
      throw std::invalid_argument(fmt::format(
          "write_particles_vtp('{}'): the field {} has {} entries for {} positions; give one "
          "per sphere or none",
          path.string(), what, m, n));
    }
  };
  check(f.radius.size(), "radius");
  check(f.clump.size(), "clump");
  check(f.velocity.size(), "velocity");
  check(f.force.size(), "force");
  core::VtkAppendedData a;
  std::string body = fmt::format(
      "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" "
      "NumberOfPolys=\"0\">\n<Points>\n",
      n, n);
  body += a.array("", "Points", 3, values(f.position), 3 * n);
  body += "</Points>\n<PointData>\n";
  if (!f.radius.empty()) body += a.array("", "radius", 1, f.radius.data(), n);
  if (!f.clump.empty()) body += a.array("", "clump", 1, f.clump.data(), n);
  if (!f.velocity.empty()) body += a.array("", "velocity", 3, values(f.velocity), 3 * n);
  if (!f.force.empty()) body += a.array("", "force", 3, values(f.force), 3 * n);
  body += "</PointData>\n<Verts>\n";
  // Each point its own vertex cell: ParaView shows PolyData points only as cells.
  std::vector<std::int64_t> conn(n), offs(n);
  for (std::size_t i = 0; i < n; ++i) {
    conn[i] = static_cast<std::int64_t>(i);
    offs[i] = static_cast<std::int64_t>(i + 1);
  }
  body += a.array("", "connectivity", 1, conn.data(), n);
  body += a.array("", "offsets", 1, offs.data(), n);
  body += "</Verts>\n</Piece>\n";
  write_polydata(path, body, a);
}

void write_force_chains_vtp(const std::filesystem::path& path, std::span<const ChainSegment> c) {
  const std::size_t n = c.size();
  std::vector<double> pts(6 * n), force(n);
  std::vector<std::int64_t> conn(2 * n), offs(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      pts[6 * i + static_cast<std::size_t>(k)] = c[i].a[k];
      pts[6 * i + 3 + static_cast<std::size_t>(k)] = c[i].b[k];
    }
    force[i] = c[i].force;
    conn[2 * i] = static_cast<std::int64_t>(2 * i);
    conn[2 * i + 1] = static_cast<std::int64_t>(2 * i + 1);
    offs[i] = static_cast<std::int64_t>(2 * i + 2);
  }
  core::VtkAppendedData a;
  std::string body = fmt::format(
      "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" "
      "NumberOfPolys=\"0\">\n<Points>\n",
      2 * n, n);
  body += a.array("", "Points", 3, pts.data(), 6 * n);
  body += "</Points>\n<CellData Scalars=\"force\">\n";
  body += a.array("", "force", 1, force.data(), n);
  body += "</CellData>\n<Lines>\n";
  body += a.array("", "connectivity", 1, conn.data(), 2 * n);
  body += a.array("", "offsets", 1, offs.data(), n);
  body += "</Lines>\n</Piece>\n";
  write_polydata(path, body, a);
}

std::vector<Eigen::Vector3d> sphere_contact_forces(const Engine& engine,
                                                   std::span<const ContactRecord> contacts) {
  std::vector<Eigen::Vector3d> f(engine.sphere_count(), Eigen::Vector3d::Zero());
  for (const auto& r : contacts) {
    f[static_cast<std::size_t>(r.sphere_a)] += r.force;
    if (r.sphere_b >= 0) f[static_cast<std::size_t>(r.sphere_b)] -= r.force;
  }
  return f;
}

std::vector<ChainSegment> force_chains(const Engine& engine,
                                       std::span<const ContactRecord> contacts,
                                       double force_threshold) {
  std::vector<ChainSegment> seg;
  const auto x = engine.sphere_positions();
  for (const auto& r : contacts) {
    const double fn = std::abs(r.force.dot(r.normal));
    if (fn < force_threshold) continue;
    const Eigen::Vector3d a = x[static_cast<std::size_t>(r.sphere_a)];
    const Eigen::Vector3d b = r.sphere_b >= 0 ? x[static_cast<std::size_t>(r.sphere_b)] : r.point;
    seg.push_back({a, b, fn});
  }
  return seg;
}

void write_particles_vtp(const std::filesystem::path& path, const Engine& engine,
                         const ParticleFields& fields, std::span<const ContactRecord> contacts) {
  std::vector<Eigen::Vector3d> force;
  if (fields.force) force = sphere_contact_forces(engine, contacts);
  ParticleFrame frame;
  frame.position = engine.sphere_positions();
  if (fields.radius) frame.radius = engine.sphere_radii();
  if (fields.clump) frame.clump = engine.sphere_clumps();
  if (fields.velocity) frame.velocity = engine.sphere_velocities();
  frame.force = force;
  write_particles_vtp(path, frame);
}

void write_particles_vtp(const std::filesystem::path& path, const Engine& engine,
                         const ParticleFields& fields) {
  const std::vector<ContactRecord> contacts =
      fields.force ? engine.contacts() : std::vector<ContactRecord>{};
  write_particles_vtp(path, engine, fields, contacts);
}

void write_force_chains_vtp(const std::filesystem::path& path, const Engine& engine,
                            std::span<const ContactRecord> contacts, double force_threshold) {
  write_force_chains_vtp(path, force_chains(engine, contacts, force_threshold));
}

void write_force_chains_vtp(const std::filesystem::path& path, const Engine& engine,
                            double force_threshold) {
  write_force_chains_vtp(path, engine, engine.contacts(), force_threshold);
}

}  // namespace trackbed::granular
