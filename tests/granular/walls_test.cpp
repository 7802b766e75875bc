// Boundaries: triangle-mesh walls against the analytic plane, STL import, free bodies.
#include "trackbed/granular/walls.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>

#include "trackbed/granular/engine.hpp"

using namespace trackbed::granular;

namespace {

constexpr double kR = 0.01;

// A flat square [-L, L]^2 at z = 0 split into n x n cells of two triangles each.
TriangleMesh flat_grid(double half, int n) {
  TriangleMesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.vertices.emplace_back(-half + 2 * half * i / n, -half + 2 * half * j / n, 0.0);
  auto id = [n](int i, int j) { return static_cast<std::int32_t>(i + (n + 1) * j); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

struct Rebound {
  Eigen::Vector3d v, w;
};

Rebound drop(const std::shared_ptr<Boundary>& wall, const Eigen::Vector3d& where) {
  Material m;
  m.friction = 0.5;
  m.restitution = 0.5;
  EngineSettings s;
  s.gravity.setZero();
  Engine eng(s);
  eng.add_material(m);
  ClumpInit init;
  init.position = where + Eigen::Vector3d(0, 0, kR + 1e-7);
  init.velocity = Eigen::Vector3d(0.4, 0.3, -1.0);  // oblique: slides across triangle edges
  eng.add_clump(eng.add_template(ClumpTemplate::sphere(kR, m.density)), init);
  eng.add_boundary(wall);
  while (!(eng.clump_positions()[0].z() > kR + 1e-6 && eng.clump_velocities()[0].z() > 0))
    eng.step();
  const auto st = eng.clump_state(0);
  return {st.velocity, st.angular_velocity};
}

}  // namespace

TEST(TriangleMeshWall, FlatMeshGivesThePlaneReboundEverywhere) {
  auto plane =
      std::make_shared<PlaneWall>("plane", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0);
  const double half = 0.1;
  const int n = 4;  // cell 0.05 m
  const double cell = 2 * half / n;
  // Interior of a triangle, on a cell edge, on a diagonal, on a vertex, just before an edge.
  const std::vector<Eigen::Vector3d> spots{
      {0.013, -0.021, 0}, {0.0, 0.017, 0},  {cell * 0.5, cell * 0.5, 0},
      {0.0, 0.0, 0},      {cell, -cell, 0}, {-1e-5, 0.01, 0}};
  const Rebound ref = drop(plane, Eigen::Vector3d::Zero());
  ASSERT_GT(ref.w.norm(), 1.0);  // friction acted
  for (const auto& p : spots) {
    auto mesh = std::make_shared<RigidWall>("grid", flat_grid(half, n), 0);
    EXPECT_EQ(mesh->facet_count(), 1u);
    const Rebound r = drop(mesh, p);
    EXPECT_LT((r.v - ref.v).norm(), 1e-9 * ref.v.norm()) << "at " << p.transpose();
    EXPECT_LT((r.w - ref.w).norm(), 1e-9 * ref.w.norm()) << "at " << p.transpose();
  }
}

TEST(TriangleMeshWall, BoxEdgeGivesOneContactWithEdgeNormal) {
  TriangleMesh box;
  box.add_box(Eigen::Vector3d(-0.1, -0.1, -0.1), Eigen::Vector3d(0.1, 0.1, 0.0));
  RigidWall wall("box", box, 0);
  EXPECT_EQ(wall.facet_count(), 6u);
  std::vector<Eigen::Vector3d> x{
      Eigen::Vector3d(0.1 + 0.005, 0.0, 0.005)};  // beyond the top +x edge
  std::vector<Eigen::Vector3d> v{Eigen::Vector3d::Zero()};
  std::vector<double> r{0.0075};
  std::vector<BoundaryContact> out;
  wall.begin_step(0.0, 1e-6);
  wall.find_contacts(SphereView{x, v, r}, 0.0, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].normal.x(), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(out[0].normal.z(), std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(out[0].gap, std::sqrt(2.0) * 0.005 - 0.0075, 1e-12);
  // Above the top face near the edge: only the face contact.
  x[0] = Eigen::Vector3d(0.099, 0.0, 0.007);
  out.clear();
  wall.find_contacts(SphereView{x, v, r}, 0.0, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].normal.z(), 1.0, 1e-15);
  EXPECT_NEAR(out[0].gap, -0.0005, 1e-12);
}

TEST(Stl, ReadsAsciiAndBinaryBoxes) {
  TriangleMesh box;
  box.add_box(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 2, 3));
  const auto dir = std::filesystem::temp_directory_path();
  const auto ascii = dir / "trackbed_dem_box_ascii.stl",
             binary = dir / "trackbed_dem_box_binary.stl";
  {
    std::ofstream f(ascii);
    f << "solid box\n";
    for (const auto& t : box.triangles) {
      f << " facet normal 0 0 0\n  outer loop\n";
      for (auto k : t) {
        const auto& p = box.vertices[static_cast<std::size_t>(k)];
        f << "   vertex " << p.x() * 1000 << " " << p.y() * 1000 << " " << p.z() * 1000 << "\n";
      }
      f << "  endloop\n endfacet\n";
    }
    f << "endsolid box\n";
  }
  {
    std::ofstream f(binary, std::ios::binary);
    char header[80] = "solid but binary";
    f.write(header, 80);
    const auto n = static_cast<std::uint32_t>(box.triangles.size());
    f.write(reinterpret_cast<const char*>(&n), 4);
    for (const auto& t : box.triangles) {
      float rec[12] = {0, 0, 0};
      for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a)
          rec[3 + 3 * k + a] = static_cast<float>(box.vertices[static_cast<std::size_t>(t[k])][a]);
      f.write(reinterpret_cast<const char*>(rec), sizeof rec);
      const std::uint16_t attr = 0;
      f.write(reinterpret_cast<const char*>(&attr), 2);
    }
  }
  const TriangleMesh a = read_stl(ascii.string(), 1e-3), b = read_stl(binary.string());
  for (const TriangleMesh* m : {&a, &b}) {
    EXPECT_EQ(m->triangles.size(), 12u);
    EXPECT_EQ(m->vertices.size(), 8u);
    RigidWall w("stl", *m, 0);
    EXPECT_EQ(w.facet_count(), 6u);
    double vol = 0.0;  // divergence theorem: outward orientation gives +volume
    for (const auto& t : m->triangles)
      vol += m->vertices[static_cast<std::size_t>(t[0])].dot(
                 m->vertices[static_cast<std::size_t>(t[1])].cross(
                     m->vertices[static_cast<std::size_t>(t[2])])) /
             6.0;
    EXPECT_NEAR(vol, 6.0, 1e-9);
  }
  std::filesystem::remove(ascii);
  std::filesystem::remove(binary);
  EXPECT_THROW((void)read_stl((dir / "does_not_exist.stl").string()), std::runtime_error);
}

TEST(RigidWall, FreeSleeperFallsUnderGravityAndLoad) {
  // A free box with vertical-only motion and a downward load accelerates at g + F/m.
  TriangleMesh box;
  box.add_box(Eigen::Vector3d(-0.75, -0.115, -0.1), Eigen::Vector3d(0.75, 0.115, 0.1));
  RigidPose pose;
  pose.position = Eigen::Vector3d(0, 0, 1.0);
  RigidWall sleeper("sleeper", box, 0, pose);
  sleeper.set_free(100.0, Eigen::Vector3d(1, 10, 10), Eigen::Vector3d(0, 0, -9.81));
  sleeper.set_load([](double) { return Eigen::Vector3d(5.0, 0.0, -1000.0); });
  sleeper.set_constraints(Eigen::Vector3d(0, 0, 1), true);
  const double dt = 1e-4;
  for (int k = 0; k < 1000; ++k) {
    sleeper.begin_step((k + 1) * dt, dt);
    sleeper.end_step((k + 1) * dt, dt);
  }
  const double t = 0.1, a = -9.81 - 10.0;
  EXPECT_NEAR(sleeper.pose().position.z(), 1.0 + 0.5 * a * t * t, 1e-10);
  EXPECT_NEAR(sleeper.pose().velocity.z(), a * t, 1e-10);
  EXPECT_EQ(sleeper.pose().position.x(), 0.0);
}

TEST(RigidWall, PrescribedMotionMovesTheContactVelocity) {
  TriangleMesh box;
  box.add_box(Eigen::Vector3d(-0.1, -0.1, -0.1), Eigen::Vector3d(0.1, 0.1, 0.0));
  RigidWall wall("pusher", box, 0);
  wall.set_prescribed_motion([](double t) {
    RigidPose p;
    p.position = Eigen::Vector3d(0.0, 0.0, 0.2 * t);
    p.velocity = Eigen::Vector3d(0.0, 0.0, 0.2);
    return p;
  });
  wall.begin_step(0.5, 1e-6);
  EXPECT_NEAR(wall.pose().position.z(), 0.1, 1e-15);
  std::vector<Eigen::Vector3d> x{Eigen::Vector3d(0, 0, 0.105)}, v{Eigen::Vector3d::Zero()};
  std::vector<double> r{0.01};
  std::vector<BoundaryContact> out;
  wall.find_contacts(SphereView{x, v, r}, 0.0, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].gap, -0.005, 1e-12);
  EXPECT_NEAR(out[0].velocity.z(), 0.2, 1e-15);
}
