// A coupled DEM-FEM driver written outside the trackbed tree, built against the
// installed package: 48 spheres poured into a box onto an elastic hex20 block (the
// block's top face set is the DEM-FEM interface: FaceSetSurface + FeSurfaceBoundary),
// the DEM engine and the Newmark solver advanced together by the SubcyclingDriver
// through the library's subdomain adapters; a free plate is then laid on the bed and
// loaded. Prints the plate's settlement under the load, and checks the statics: at
// rest the block's support reaction equals the weight of bed and plate plus the load
// (the side walls are frictionless) within 2 %; exits non-zero otherwise. The problem is
// tiny: run it with OMP_NUM_THREADS=1 (threads spinning on busy cores cost seconds).
#include <trackbed/continuum/face_set_surface.hpp>
#include <trackbed/continuum/mesh_generator.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/newmark.hpp>
#include <trackbed/coupling/fe_surface_boundary.hpp>
#include <trackbed/coupling/subcycling.hpp>
#include <trackbed/coupling/subdomains.hpp>
#include <trackbed/coupling/version.hpp>
#include <trackbed/granular/engine.hpp>
#include <trackbed/granular/walls.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

namespace cn = trackbed::continuum;
namespace cp = trackbed::coupling;
namespace gr = trackbed::granular;

constexpr double kG = 9.81;        // [m/s^2]
constexpr double kSide = 0.16;     // box and block side [m]
constexpr double kRadius = 0.015;  // sphere radius [m]
constexpr double kLoad = 200.0;    // load on the plate [N] (7.8 kPa)

int main() {
  // FE block: 0.16 m x 0.16 m x 0.08 m, top at z = 0, bottom clamped, E = 50 MPa.
  cn::BoxMeshSpec spec;
  spec.lengths = Eigen::Vector3d(kSide, kSide, 0.08);
  spec.nx = spec.ny = 2;
  spec.origin = Eigen::Vector3d(0.0, 0.0, -0.08);
  cn::Model model(cn::make_box_mesh(spec), {cn::Region{cn::LinearElastic{5e7, 0.3}, 2000.0}});
  model.fix_node_set("z_min", {true, true, true});
  cn::DynamicOptions fe_options;
  fe_options.damping.mass = 300.0;  // Rayleigh damping [1/s], [s]: the block comes to rest
  fe_options.damping.stiffness = 1e-4;
  cn::Newmark fe(model, fe_options);
  fe.initialize(0.0);
  cn::FaceSetSurface surface(fe, "z_max");

  // DEM: stones, the FE face's material (its E and nu: those of the block), plate,
  // frictionless side walls. Local damping brings the bed to rest quickly.
  gr::EngineSettings settings;
  settings.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  settings.local_damping = 0.3;
  settings.threads = 1;
  gr::Engine engine(settings);
  gr::Material stone;
  stone.youngs_modulus = 5e7;  // soft stones [Pa]: a long time step
  const int stone_id = engine.add_material(stone);
  gr::Material face = stone;
  face.youngs_modulus = 5e7;
  face.poisson_ratio = 0.3;
  const int face_id = engine.add_material(face);
  gr::Material wall = stone;
  wall.friction = 0.0;
  const int wall_id = engine.add_material(wall);
  engine.add_template(gr::ClumpTemplate::sphere(kRadius, stone.density, stone_id));
  cp::FeSurfaceBoundaryOptions interface_options;
  interface_options.material = face_id;
  auto interface = std::make_shared<cp::FeSurfaceBoundary>(surface, interface_options);
  engine.add_boundary(interface);
  for (int axis = 0; axis < 2; ++axis) {
    const Eigen::Vector3d n = Eigen::Vector3d::Unit(axis);
    engine.add_boundary(
        std::make_shared<gr::PlaneWall>("low", Eigen::Vector3d::Zero(), n, wall_id));
    engine.add_boundary(std::make_shared<gr::PlaneWall>("high", kSide * n, -n, wall_id));
  }
  // 48 spheres on a 4 x 4 lattice, 3 layers, slightly jittered.
  for (int k = 0; k < 48; ++k) {
    gr::ClumpInit init;
    const double jitter = 0.1 * kRadius * std::sin(12.9898 * k);
    init.position =
        Eigen::Vector3d((k % 4 + 0.5) * kSide / 4 + jitter, (k / 4 % 4 + 0.5) * kSide / 4 - jitter,
                        1.2 * kRadius + (k / 16) * 2.4 * kRadius);
    engine.add_clump(0, init);
  }
  const double dt = engine.estimate_time_step();
  engine.set_time_step(dt);

  cp::GranularSubdomain dem_side(engine);
  cp::NewmarkSubdomain fe_side(fe);
  cp::SubcyclingOptions options;
  options.substeps = 20;  // DEM steps per FE step
  options.dem_time_step = dt;
  cp::SubcyclingDriver driver(dem_side, fe_side, *interface, options);

  // Bottom reaction of the block, static part K0 u [N] (upward positive).
  const auto support = [&] {
    const Eigen::VectorXd r = model.elastic_stiffness() * fe.displacement();
    double z = 0.0;
    for (const auto node : model.node_set("z_min")) z += r[3 * node + 2];
    return z;
  };
  double bed_top = 0.0, bed_mass = 0.0;
  driver.run_until(0.4);  // pour and settle
  for (std::size_t c = 0; c < engine.clump_count(); ++c) {
    const auto s = engine.clump_state(static_cast<int>(c));
    bed_top = std::max(bed_top, s.position.z() + kRadius);
    bed_mass += s.mass;
  }

  // The plate: a free rigid box on the bed, vertical motion only, loaded after 0.05 s.
  gr::TriangleMesh box;
  const double h = 0.02, a = 0.49 * kSide;
  box.add_box(Eigen::Vector3d(-a, -a, -0.5 * h), Eigen::Vector3d(a, a, 0.5 * h));
  gr::RigidPose pose;
  pose.position = Eigen::Vector3d(0.5 * kSide, 0.5 * kSide, bed_top + 0.5 * h + 1e-4);
  auto plate = std::make_shared<gr::RigidWall>("plate", box, wall_id, pose);
  const double plate_mass = 7850.0 * 4 * a * a * h;  // steel [kg]
  plate->set_free(plate_mass, Eigen::Vector3d::Constant(plate_mass * 1e-3), settings.gravity);
  plate->set_constraints(Eigen::Vector3d::UnitZ(), true);
  const double t_load = driver.time() + 0.05;
  plate->set_load([t_load](double t) { return Eigen::Vector3d(0, 0, t < t_load ? 0.0 : -kLoad); });
  engine.add_boundary(plate);

  driver.run_until(t_load);  // seated under its weight
  const double z_seated = plate->pose().position.z();
  driver.run_until(t_load + 0.3);  // loaded
  const double settlement = z_seated - plate->pose().position.z();
  const double carried = (bed_mass + plate_mass) * kG + kLoad;
  const double reaction = support();
  std::printf(
      "custom_driver (trackbed %s): %zu spheres on %zu hex20, %d DEM steps of %.3g s "
      "per FE step; plate settlement under %.0f N: %.4g mm; support reaction %.2f N, "
      "weight + load %.2f N\n",
      trackbed::version(), engine.sphere_count(), model.mesh().elements.size(),
      driver.options().substeps, dt, kLoad, 1e3 * settlement, reaction, carried);
  if (!(std::abs(reaction - carried) <= 0.02 * carried) || !(settlement > 0.0)) {
    std::printf("custom_driver: FAILED: the support does not carry the weight and the load\n");
    return 1;
  }
  return 0;
}
