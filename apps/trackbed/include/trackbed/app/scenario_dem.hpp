#pragma once
/// \file
/// The [dem] section of a scenario, typed: the DEM-only model from primitives
/// (scenario.kind = "dem"): explicit spheres, generated packs, plane walls and
/// the probes written as CSV. The loader (scenario.cpp) fills it from the
/// validated table; the schema (scenario_schema.cpp) holds the keys' units,
/// ranges and defaults. Lists keep the file's order, which is the order the
/// messages and the probes' indices use.

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace trackbed::app {

/// One [[dem.sphere]]: a one-sphere clump.
struct DemSphere {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< centre [m]
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< initial velocity [m/s]
  Eigen::Vector3d spin = Eigen::Vector3d::Zero();      ///< initial angular velocity [rad/s]
  double radius = 0.0;                                 ///< radius [m], > 0
  std::string material;                                ///< material name (in [materials])
  bool fixed = false;                                  ///< held in place
};

/// One [[dem.plane]]: an infinite wall.
struct DemPlane {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< a point of the plane [m]
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< normal towards the particles [-]
  std::string material;                              ///< material name (in [materials])
};

/// One [[dem.pack]]: spheres on a jittered cubic lattice filling a box.
struct DemPack {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();  ///< box lower corner [m]
  Eigen::Vector3d max = Eigen::Vector3d::Zero();  ///< box upper corner [m]
  double radius = 0.0;                            ///< sphere radius [m], > 0
  double spacing = 0.0;                           ///< lattice pitch / diameter [-]
  double jitter = 0.0;                            ///< random offset / radius [-]
  std::int64_t count = 0;                         ///< spheres to place [-]; 0: fill the box
  std::string material;                           ///< material name (in [materials])
};

/// One [[dem.probe]]: a sphere's state or a plane's force as CSV columns.
struct DemProbe {
  std::string name;        ///< column prefix
  std::string what;        ///< "sphere" or "plane"
  std::int64_t index = 0;  ///< sphere or plane index, from 0 in file order [-]
};

/// [dem]: the DEM-only model. Always filled (the schema fills the table in);
/// the loader requires a sphere or a pack for kind "dem".
struct DemPrimitives {
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();  ///< gravitational acceleration [m/s^2]
  std::vector<DemSphere> spheres;                     ///< [[dem.sphere]], in file order
  std::vector<DemPlane> planes;                       ///< [[dem.plane]], in file order
  std::vector<DemPack> packs;                         ///< [[dem.pack]], in file order
  std::vector<DemProbe> probes;                       ///< [[dem.probe]], in file order
  double local_damping = 0.0;                         ///< Cundall local damping [-]
};

}  // namespace trackbed::app
