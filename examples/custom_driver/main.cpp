// A coupled DEM-FEM driver written outside the trackbed tree, built against the
// installed package: 36 two-sphere clumps poured into a box onto an elastic hex20
// block, coupled at the block's top face set by coupling::CoupledModel (which picks
// the load sampling, the DEM copy of the block's E and nu, the start times and the
// FE/DEM step ratio), then a free plate laid on the bed and loaded. Prints the
// plate's settlement under the load and checks the statics: at rest the block's
// support reaction equals the weight of bed and plate plus the load (the side walls
// are frictionless) within 2 %; exits non-zero otherwise. Writes one ParaView frame
// of the settled bed (granular/particle_vtk.hpp): the spheres as bed.vtp and the force
// chains as bed_chains.vtp, in the folder given as its argument (default: the system's
// temporary folder / custom_driver). The problem is tiny: run it with OMP_NUM_THREADS=1
// (threads spinning on busy cores cost seconds).
#include <trackbed/continuum/mesh_generator.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/newmark.hpp>
#include <trackbed/coupling/coupled_model.hpp>
#include <trackbed/coupling/version.hpp>
#include <trackbed/granular/engine.hpp>
#include <trackbed/granular/particle_vtk.hpp>
#include <trackbed/granular/walls.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numbers>

namespace cn = trackbed::continuum;
namespace cp = trackbed::coupling;
namespace gr = trackbed::granular;

constexpr double kG = 9.81;        // [m/s^2]
constexpr double kSide = 0.16;     // box and block side [m]
constexpr double kRadius = 0.012;  // sphere radius [m]
constexpr double kLoad = 200.0;    // load on the plate [N] (7.8 kPa)

// Two touching spheres of radius r on the x axis: mass properties in closed form.
gr::ClumpTemplate pair_of_spheres(double r, double density, int material) {
  const double m = 4.0 / 3.0 * std::numbers::pi * r * r * r * density;  // one sphere
  const double own = 0.4 * m * r * r;                                   // its 2/5 m r^2
  return gr::ClumpTemplate::from_principal(
      {Eigen::Vector3d(-r, 0, 0), Eigen::Vector3d(r, 0, 0)}, {r, r}, 2 * m,
      Eigen::Vector3d(2 * own, 2 * (own + m * r * r), 2 * (own + m * r * r)), material);
}

int main(int argc, char** argv) {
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

  // DEM: soft stones (a long time step), frictionless side walls; local damping
  // brings the bed to rest quickly.
  gr::EngineSettings settings;
  settings.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  settings.local_damping = 0.3;
  settings.threads = 1;
  settings.time_step_fraction = 0.1;  // half the default: ~50 steps per impact on the block
  gr::Engine engine(settings);
  gr::Material stone;
  stone.youngs_modulus = 5e7;  // [Pa]
  const int stone_id = engine.add_material(stone);
  gr::Material wall = stone;
  wall.friction = 0.0;
  const int wall_id = engine.add_material(wall);
  engine.add_template(pair_of_spheres(kRadius, stone.density, stone_id));
  // 36 clumps on a 3 x 3 lattice, 4 layers, each turned about z and tilted (so
  // that they fall into a bed, not stay stacked in columns).
  for (int k = 0; k < 36; ++k) {
    gr::ClumpInit init;
    const double shift = 0.15 * kSide / 3 * (k / 9 % 2 == 0 ? 1 : -1);  // per layer [m]
    init.position =
        Eigen::Vector3d((k % 3 + 0.5) * kSide / 3 + shift, (k / 3 % 3 + 0.5) * kSide / 3 - shift,
                        1.5 * kRadius + (k / 9) * 3.0 * kRadius);
    init.orientation = Eigen::AngleAxisd(0.7 * k, Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX());
    engine.add_clump(0, init);
  }

  // The coupling: the block's top face set "z_max" becomes a boundary of the engine.
  cp::CoupledModelOptions options;
  options.energy_tolerance = 0.05;  // of an impact on the block (sets the FE step)
  options.surface_contact = stone;  // friction and restitution of the face (E, nu: the block's)
  cp::CoupledModel coupled(engine, fe, "z_max", options);
  for (int axis = 0; axis < 2; ++axis) {
    const Eigen::Vector3d n = Eigen::Vector3d::Unit(axis);
    engine.add_boundary(
        std::make_shared<gr::PlaneWall>("low", Eigen::Vector3d::Zero(), n, wall_id));
    engine.add_boundary(std::make_shared<gr::PlaneWall>("high", kSide * n, -n, wall_id));
  }
  coupled.run_until(0.4);  // pour and settle

  // One ParaView frame of the settled bed: the spheres with all their fields, and the
  // force chains of the contacts that carry at least one clump's weight.
  const std::filesystem::path frames =
      argc > 1 ? std::filesystem::path(argv[1])
               : std::filesystem::temp_directory_path() / "custom_driver";
  std::filesystem::create_directories(frames);
  const auto contacts = engine.contacts();
  gr::write_particles_vtp(frames / "bed.vtp", engine, gr::ParticleFields{}, contacts);
  const double clump_weight = engine.clump_state(0).mass * kG;  // [N]
  const auto chains = gr::force_chains(engine, contacts, clump_weight);
  gr::write_force_chains_vtp(frames / "bed_chains.vtp", chains);
  std::printf(
      "custom_driver: wrote %s (%zu spheres) and %s (%zu of %zu contacts carry >= %.3g N)\n",
      (frames / "bed.vtp").string().c_str(), engine.sphere_count(),
      (frames / "bed_chains.vtp").string().c_str(), chains.size(), contacts.size(), clump_weight);

  // The plate: a free rigid box on the bed, vertical motion only, loaded after 0.05 s.
  double bed_top = 0.0, bed_mass = 0.0;
  const auto x = engine.sphere_positions();
  for (const auto& p : x) bed_top = std::max(bed_top, p.z() + kRadius);
  for (std::size_t c = 0; c < engine.clump_count(); ++c)
    bed_mass += engine.clump_state(static_cast<int>(c)).mass;
  gr::TriangleMesh box;
  const double h = 0.02, a = 0.49 * kSide;
  box.add_box(Eigen::Vector3d(-a, -a, -0.5 * h), Eigen::Vector3d(a, a, 0.5 * h));
  gr::RigidPose pose;
  pose.position = Eigen::Vector3d(0.5 * kSide, 0.5 * kSide, bed_top + 0.5 * h + 1e-4);
  auto plate = std::make_shared<gr::RigidWall>("plate", box, wall_id, pose);
  const double plate_mass = 7850.0 * 4 * a * a * h;  // steel [kg]
  plate->set_free(plate_mass, Eigen::Vector3d::Constant(plate_mass * 1e-3), settings.gravity);
  plate->set_constraints(Eigen::Vector3d::UnitZ(), true);
  const double t_load = coupled.time() + 0.05;
  plate->set_load([t_load](double t) { return Eigen::Vector3d(0, 0, t < t_load ? 0.0 : -kLoad); });
  engine.add_boundary(plate);

  coupled.run_until(t_load);  // seated under its weight
  const double z_seated = plate->pose().position.z();
  coupled.run_until(t_load + 0.3);  // loaded
  const double settlement = z_seated - plate->pose().position.z();

  // Bottom reaction of the block, static part K0 u [N] (upward positive), averaged
  // over 0.1 s more: the plate rings on the bed, undamped.
  const auto support = [&] {
    const Eigen::VectorXd r = model.elastic_stiffness() * fe.displacement();
    double z = 0.0;
    for (const auto node : model.node_set("z_min")) z += r[3 * node + 2];
    return z;
  };
  double reaction = 0.0;
  int samples = 0;
  while (coupled.time() < t_load + 0.4) {
    coupled.step();
    reaction += support();
    ++samples;
  }
  reaction /= samples;
  const double carried = (bed_mass + plate_mass) * kG + kLoad;
  std::printf(
      "custom_driver (trackbed %s): %zu clumps on %zu hex20, %d DEM steps of %.3g s per FE "
      "step; plate settlement under %.0f N: %.4g mm; support reaction %.2f N, weight + load "
      "%.2f N\n",
      trackbed::version(), engine.clump_count(), model.mesh().elements.size(),
      coupled.driver().options().substeps, engine.time_step(), kLoad, 1e3 * settlement, reaction,
      carried);
  if (!(std::abs(reaction - carried) <= 0.02 * carried) || !(settlement > 0.0)) {
    std::printf("custom_driver: FAILED: the support does not carry the weight and the load\n");
    return 1;
  }
  return 0;
}
