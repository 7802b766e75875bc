// ParaView output of a bed (particle_vtk.hpp): a small engine's particle and force-chain
// files read back with a reader of VTK's raw appended layout written here, against the
// engine's own arrays (bit for bit), Newton's third law, and brute-force counts.
#include "trackbed/granular/particle_vtk.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;
namespace fs = std::filesystem;

namespace {

// A .vtp read back: the Piece element's counts and each named DataArray's values as
// raw bytes, found from the DataArray offsets into the appended block.
struct VtpFile {
  std::string xml;  // everything before the appended block
  std::map<std::string, std::string> arrays;
  std::map<std::string, std::string> types;

  [[nodiscard]] std::size_t piece_count(const std::string& attribute) const {
    const auto at = xml.find(attribute + "=\"");
    EXPECT_NE(at, std::string::npos) << attribute;
    return at == std::string::npos ? 0 : std::stoul(xml.substr(at + attribute.size() + 2));
  }
  template <class T>
  [[nodiscard]] std::vector<T> values(const std::string& name) const {
    const auto it = arrays.find(name);
    if (it == arrays.end()) {
      ADD_FAILURE() << "no array " << name;
      return {};
    }
    EXPECT_EQ(it->second.size() % sizeof(T), 0u) << name;
    std::vector<T> v(it->second.size() / sizeof(T));
    // An empty array (no force chains) has no data pointer to copy from or to.
    if (!v.empty()) std::memcpy(v.data(), it->second.data(), v.size() * sizeof(T));
    return v;
  }
};

// Reads every DataArray of `path` (their Name, or "Points" for one without a name).
VtpFile read_vtp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  VtpFile f;
  const std::string marker = "<AppendedData encoding=\"raw\">\n_";
  const auto block = s.find(marker);
  if (block == std::string::npos) {
    ADD_FAILURE() << path << ": no raw appended block";
    return f;
  }
  f.xml = s.substr(0, block);
  const std::size_t data = block + marker.size();
  const auto attribute = [](const std::string& element, const std::string& name) {
    const auto at = element.find(" " + name + "=\"");
    if (at == std::string::npos) return std::string();
    const auto from = at + name.size() + 3;
    return element.substr(from, element.find('"', from) - from);
  };
  for (auto at = f.xml.find("<DataArray"); at != std::string::npos;
       at = f.xml.find("<DataArray", at + 1)) {
    const std::string element = f.xml.substr(at, f.xml.find("/>", at) - at);
    std::string name = attribute(element, "Name");
    const std::size_t offset = std::stoul(attribute(element, "offset"));
    std::uint64_t bytes = 0;
    std::memcpy(&bytes, s.data() + data + offset, sizeof bytes);
    EXPECT_LE(data + offset + sizeof bytes + bytes, s.size()) << path << " " << name;
    f.arrays[name] = s.substr(data + offset + sizeof bytes, bytes);
    f.types[name] = attribute(element, "type");
  }
  const std::string tail = "\n</AppendedData>\n</VTKFile>\n";
  EXPECT_TRUE(s.size() >= tail.size() && s.substr(s.size() - tail.size()) == tail) << path;
  return f;
}

// Three spheres of radius r and 0.8 r, mass properties supplied (as engine_test.cpp).
ClumpTemplate three_sphere(double r, double density) {
  const double m = 3 * 4.0 / 3.0 * 3.141592653589793 * r * r * r * density;
  return ClumpTemplate::from_principal(
      {Eigen::Vector3d(0.8 * r, -0.3 * r, 0), Eigen::Vector3d(-0.8 * r, -0.3 * r, 0),
       Eigen::Vector3d(0, 0.6 * r, 0)},
      {r, r, 0.8 * r}, m, Eigen::Vector3d(0.9, 1.2, 1.9) * m * r * r * 0.4);
}

// 18 clumps (54 spheres) dropped into a box and stepped for 0.2 s, until they press on
// its floor and walls and on each other.
Engine settled_bed() {
  EngineSettings s;
  s.threads = 1;
  s.local_damping = 0.3;  // to rest quickly
  Engine eng(s);
  Material m;
  m.restitution = 0.3;
  m.friction = 0.5;
  eng.add_material(m);
  const int t = eng.add_template(three_sphere(0.01, m.density));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 2; ++k)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        ClumpInit init;
        init.position = Eigen::Vector3d(0.045 * (i - 1), 0.045 * (j - 1), 0.025 + 0.045 * k) +
                        0.002 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.orientation = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
        eng.add_clump(t, init);
      }
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  for (int axis = 0; axis < 2; ++axis)  // a box just wider than the 3 x 3 lattice
    for (double side : {-1.0, 1.0})
      eng.add_boundary(std::make_shared<PlaneWall>("side",
                                                   -0.066 * side * Eigen::Vector3d::Unit(axis),
                                                   side * Eigen::Vector3d::Unit(axis), 0));
  while (eng.time() < 0.2) eng.step(500);  // fallen (0.04 s) and rebounded to rest
  return eng;
}

fs::path scratch_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("trackbed_particle_vtk_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

bool bit_equal(const std::vector<double>& a, const double* b, std::size_t n) {
  return a.size() == n && (n == 0 || std::memcmp(a.data(), b, n * sizeof(double)) == 0);
}

}  // namespace

// The particle file holds the engine's positions, radii, clumps and velocities bit for
// bit, and the force field is each sphere's contact forces, summed by brute force over
// all contacts; the forces of sphere-sphere contacts cancel, so the field sums to the
// forces of the box's floor and walls (Newton's third law).
TEST(ParticleVtk, ParticleFrameReadsBackAsTheEngine) {
  const Engine eng = settled_bed();
  const auto contacts = eng.contacts();
  const std::size_t n = eng.sphere_count();
  ASSERT_EQ(n, 54u);
  // A bed, not loose spheres: the upper layer rests on the lower, the lower on the floor.
  const auto on_spheres = std::count_if(contacts.begin(), contacts.end(),
                                        [](const ContactRecord& c) { return c.sphere_b >= 0; });
  ASSERT_GE(on_spheres, 5);
  ASSERT_GE(static_cast<std::ptrdiff_t>(contacts.size()) - on_spheres, 5);
  const fs::path dir = scratch_dir("frame");
  write_particles_vtp(dir / "p.vtp", eng, ParticleFields{}, contacts);
  const VtpFile f = read_vtp(dir / "p.vtp");
  EXPECT_EQ(f.piece_count("NumberOfPoints"), n);
  EXPECT_EQ(f.piece_count("NumberOfVerts"), n);
  EXPECT_EQ(f.types.at("Points"), "Float64");
  EXPECT_EQ(f.types.at("clump"), "Int32");
  EXPECT_TRUE(bit_equal(f.values<double>("Points"), eng.sphere_positions()[0].data(), 3 * n));
  EXPECT_TRUE(bit_equal(f.values<double>("radius"), eng.sphere_radii().data(), n));
  EXPECT_TRUE(bit_equal(f.values<double>("velocity"), eng.sphere_velocities()[0].data(), 3 * n));
  const auto clump = f.values<std::int32_t>("clump");
  ASSERT_EQ(clump.size(), n);
  std::vector<int> per_clump(eng.clump_count(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(clump[i], eng.sphere_clumps()[i]) << i;
    ASSERT_GE(clump[i], 0);
    ASSERT_LT(static_cast<std::size_t>(clump[i]), per_clump.size());
    ++per_clump[static_cast<std::size_t>(clump[i])];
  }
  for (int spheres : per_clump) EXPECT_EQ(spheres, 3);

  const auto force = f.values<double>("force");
  ASSERT_EQ(force.size(), 3 * n);
  Eigen::Vector3d total = Eigen::Vector3d::Zero(), on_box = Eigen::Vector3d::Zero();
  double scale = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d brute = Eigen::Vector3d::Zero();
    for (const auto& c : contacts) {
      if (c.sphere_a == static_cast<std::int32_t>(i)) brute += c.force;
      if (c.sphere_b == static_cast<std::int32_t>(i)) brute -= c.force;
    }
    const Eigen::Vector3d written(force[3 * i], force[3 * i + 1], force[3 * i + 2]);
    EXPECT_LE((written - brute).norm(), 1e-12 * (1.0 + brute.norm())) << "sphere " << i;
    total += written;
  }
  for (const auto& c : contacts) {
    scale = std::max(scale, c.force.norm());
    if (c.sphere_b < 0) on_box += c.force;
  }
  EXPECT_GT(on_box.z(), 0.0);
  EXPECT_LE((total - on_box).norm(), 1e-12 * scale * static_cast<double>(contacts.size()));

  // Without the fields asked for, only the positions (and the vertex cells) are written.
  ParticleFields none;
  none.radius = none.clump = none.velocity = none.force = false;
  write_particles_vtp(dir / "bare.vtp", eng, none);
  const VtpFile bare = read_vtp(dir / "bare.vtp");
  EXPECT_EQ(bare.arrays.size(), 3u);  // Points, connectivity, offsets
  EXPECT_TRUE(bit_equal(bare.values<double>("Points"), eng.sphere_positions()[0].data(), 3 * n));
  const auto offsets = bare.values<std::int64_t>("offsets");
  ASSERT_EQ(offsets.size(), n);
  EXPECT_EQ(offsets.back(), static_cast<std::int64_t>(n));
  fs::remove_all(dir);
}

// The force chains above a threshold: as many line cells as a brute-force count of
// the contacts with |f . n| >= threshold, each force at least the threshold, each
// segment from a sphere centre to a sphere centre or a boundary contact's point.
TEST(ParticleVtk, ForceChainsAboveTheThresholdMatchABruteForceCount) {
  const Engine eng = settled_bed();
  const auto contacts = eng.contacts();
  std::vector<double> fn;
  for (const auto& c : contacts) fn.push_back(std::abs(c.force.dot(c.normal)));
  std::vector<double> sorted = fn;
  std::sort(sorted.begin(), sorted.end());
  const double threshold = sorted[sorted.size() / 2];  // about half the contacts
  std::size_t expected = 0;
  for (double f : fn) expected += f >= threshold ? 1 : 0;
  ASSERT_GT(expected, 5u);
  ASSERT_LT(expected, contacts.size());

  const fs::path dir = scratch_dir("chains");
  write_force_chains_vtp(dir / "c.vtp", eng, contacts, threshold);
  const VtpFile f = read_vtp(dir / "c.vtp");
  EXPECT_EQ(f.piece_count("NumberOfLines"), expected);
  EXPECT_EQ(f.piece_count("NumberOfPoints"), 2 * expected);
  const auto force = f.values<double>("force");
  const auto pts = f.values<double>("Points");
  ASSERT_EQ(force.size(), expected);
  ASSERT_EQ(pts.size(), 6 * expected);
  const auto x = eng.sphere_positions();
  const auto is_centre = [&](const double* p) {
    for (const auto& c : x)
      if (c.x() == p[0] && c.y() == p[1] && c.z() == p[2]) return true;
    return false;
  };
  const auto is_boundary_point = [&](const double* p) {
    for (const auto& c : contacts)
      if (c.sphere_b < 0 && c.point.x() == p[0] && c.point.y() == p[1] && c.point.z() == p[2])
        return true;
    return false;
  };
  for (std::size_t i = 0; i < expected; ++i) {
    EXPECT_GE(force[i], threshold) << i;
    EXPECT_TRUE(is_centre(&pts[6 * i])) << i;
    EXPECT_TRUE(is_centre(&pts[6 * i + 3]) || is_boundary_point(&pts[6 * i + 3])) << i;
  }
  const auto conn = f.values<std::int64_t>("connectivity");
  ASSERT_EQ(conn.size(), 2 * expected);
  for (std::size_t i = 0; i < conn.size(); ++i) EXPECT_EQ(conn[i], static_cast<std::int64_t>(i));

  // Threshold 0 keeps every contact; above the largest force, none (a valid empty file).
  EXPECT_EQ(force_chains(eng, contacts, 0.0).size(), contacts.size());
  write_force_chains_vtp(dir / "none.vtp", eng, 2.0 * sorted.back());
  const VtpFile empty = read_vtp(dir / "none.vtp");
  EXPECT_EQ(empty.piece_count("NumberOfLines"), 0u);
  EXPECT_TRUE(empty.values<double>("force").empty());
  fs::remove_all(dir);
}

// A field whose size is not the number of positions is refused, naming the field.
TEST(ParticleVtk, FieldOfTheWrongSizeIsRefused) {
  const std::vector<Eigen::Vector3d> x(3, Eigen::Vector3d::Zero());
  const std::vector<double> r(2, 0.01);
  ParticleFrame frame;
  frame.position = x;
  frame.radius = r;
  const fs::path dir = scratch_dir("size");
  try {
    write_particles_vtp(dir / "p.vtp", frame);
    ADD_FAILURE() << "a radius field of 2 entries for 3 spheres was written";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("radius has 2 entries for 3 positions"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "p.vtp"));
  fs::remove_all(dir);
}

// On a full disk (the temporary is a link to /dev/full) the write throws naming the
// file and the cause; the earlier frame stays byte for byte, and no temporary stays.
TEST(ParticleVtk, FailedWriteKeepsTheEarlierFile) {
  const std::vector<Eigen::Vector3d> x{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 2, 3)};
  ParticleFrame frame;
  frame.position = x;
  const fs::path dir = scratch_dir("full_disk");
  const fs::path p = dir / "p.vtp";
  write_particles_vtp(p, frame);
  std::ifstream in(p, std::ios::binary);
  const std::string before((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::create_symlink("/dev/full", dir / "p.vtp.tmp");
  const std::vector<ChainSegment> chains(1000, ChainSegment{x[0], x[1], 1.0});
  try {
    write_force_chains_vtp(p, chains);
    ADD_FAILURE() << "a write to a full disk succeeded";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot write '" + p.string() + "'"), std::string::npos) << what;
    EXPECT_NE(what.find("No space left on device"), std::string::npos) << what;
  }
  std::ifstream again(p, std::ios::binary);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(again)), std::istreambuf_iterator<char>()),
            before);
  EXPECT_FALSE(fs::exists(fs::symlink_status(dir / "p.vtp.tmp")));
  fs::remove_all(dir);
}
