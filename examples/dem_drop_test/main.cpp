// DEM-only drop test, built against the installed package (granular component only):
// a sphere falls from rest onto a plane; the contact law's parts and constants are
// chosen here (Hertz normal, viscoelastic damping calibrated at this drop's impact
// speed, Coulomb friction) and the materials of sphere and plane differ. The pair's
// properties are the mix of the two materials (granular/material.hpp: E* and G* from
// both, friction and restitution their geometric means), so the rebound speed over
// the impact speed must equal mix(sphere, plane).restitution. Prints both and exits
// non-zero if they differ by more than 1 %.
#include <trackbed/granular/engine.hpp>
#include <trackbed/granular/walls.hpp>

#include <cmath>
#include <cstdio>
#include <memory>

namespace gr = trackbed::granular;

int main() {
  constexpr double kG = 9.81;          // gravity [m/s^2]
  constexpr double kRadius = 0.02;     // sphere radius [m]
  constexpr double kDropHeight = 0.1;  // fall of the sphere's lowest point [m]
  const double impact_speed = std::sqrt(2.0 * kG * kDropHeight);  // [m/s]

  gr::EngineSettings settings;
  settings.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  settings.contact.normal = gr::NormalModel::Hertz;
  settings.contact.damping = gr::DampingModel::Viscoelastic;
  settings.contact.tangential = gr::TangentialModel::CoulombHistory;
  // The damping time is calibrated from the pair's restitution at this speed, so the
  // drop's restitution is the pair's (at other impact speeds a Hertz contact with
  // eq. (1)'s damping gives another restitution).
  settings.contact.reference_impact_speed = impact_speed;
  settings.threads = 1;
  gr::Engine engine(settings);

  gr::Material stone;  // a soft stone: a long contact, resolved in many steps
  stone.density = 2600.0;
  stone.youngs_modulus = 1e8;
  stone.poisson_ratio = 0.25;
  stone.friction = 0.6;
  stone.restitution = 0.8;
  gr::Material plate;  // a steel plate
  plate.density = 7850.0;
  plate.youngs_modulus = 2.1e11;
  plate.poisson_ratio = 0.3;
  plate.friction = 0.3;
  plate.restitution = 0.5;
  const int stone_id = engine.add_material(stone);
  const int plate_id = engine.add_material(plate);
  engine.add_template(gr::ClumpTemplate::sphere(kRadius, stone.density, stone_id));
  engine.add_boundary(std::make_shared<gr::PlaneWall>("plate", Eigen::Vector3d::Zero(),
                                                      Eigen::Vector3d::UnitZ(), plate_id));
  gr::ClumpInit init;
  init.position = Eigen::Vector3d(0.0, 0.0, kRadius + kDropHeight);
  engine.add_clump(0, init);
  engine.set_time_step(0.5 * engine.estimate_time_step());

  // Impact speed at the last step before the sphere touches, rebound speed at the
  // first step after it left.
  double v_in = 0.0, v_out = 0.0, v_before = 0.0;
  bool touched = false;
  while (engine.time() < 1.0 && v_out == 0.0) {
    engine.step(1);
    const gr::ClumpState s = engine.clump_state(0);
    const bool touching = s.position.z() < kRadius;
    if (touching && !touched) v_in = v_before;
    if (!touching && touched) v_out = s.velocity.z();
    v_before = -s.velocity.z();
    touched = touching;
  }
  const double expected = gr::mix(stone, plate).restitution;  // sqrt(0.8 x 0.5)
  const double measured = v_out / v_in;
  std::printf(
      "dem_drop_test: impact %.4f m/s (free fall %.4f), rebound %.4f m/s: restitution "
      "%.4f, the pair's (geometric mean of %.2f and %.2f) %.4f\n",
      v_in, impact_speed, v_out, measured, stone.restitution, plate.restitution, expected);
  if (!(std::abs(measured - expected) <= 0.01 * expected)) {
    std::printf("dem_drop_test: FAILED: restitution off by more than 1 %%\n");
    return 1;
  }
  return 0;
}
