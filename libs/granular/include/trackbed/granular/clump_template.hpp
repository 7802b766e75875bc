#pragma once
/// \file
/// Rigid clump templates (DESIGN.md §3.1-3.2): the spheres of one clump shape in
/// its principal frame, with its mass and principal moments. Many clumps share a
/// template; a one-sphere template is a plain sphere.

#include <Eigen/Core>

#include <string>
#include <vector>

namespace trackbed::granular {

/// The shape and mass properties of a rigid clump, in its principal frame: the
/// origin is the centre of mass and the axes are the principal axes of inertia.
struct ClumpTemplate {
  std::vector<Eigen::Vector3d> positions;  ///< sphere centres in the principal frame [m]
  std::vector<double> radii;               ///< sphere radii [m], > 0
  /// Material index per sphere (into the engine's material table); empty means all
  /// spheres use `material`.
  std::vector<int> sphere_materials;
  int material = 0;                                             ///< default material index
  double mass = 0.0;                                            ///< clump mass [kg], > 0
  Eigen::Vector3d principal_moments = Eigen::Vector3d::Zero();  ///< I1, I2, I3 [kg m^2], > 0
  std::string name;                                             ///< optional label

  /// Number of spheres.
  [[nodiscard]] std::size_t size() const { return radii.size(); }
  /// Material of sphere k.
  [[nodiscard]] int sphere_material(std::size_t k) const {
    return sphere_materials.empty() ? material : sphere_materials[k];
  }
  /// Throws std::invalid_argument naming what is wrong (sizes, non-positive radius,
  /// mass or moments, moments violating the triangle inequality I1 + I2 >= I3 ...).
  void validate() const;

  /// A solid sphere of radius r [m] and density rho [kg/m^3]:
  /// m = 4/3 pi r^3 rho, I = 2/5 m r^2.
  [[nodiscard]] static ClumpTemplate sphere(double radius, double density, int material = 0);
  /// A clump with the given spheres whose mass properties are supplied by the
  /// caller (e.g. from the voxel integration of DESIGN.md §3.1): positions must
  /// already be in the principal frame.
  [[nodiscard]] static ClumpTemplate from_principal(std::vector<Eigen::Vector3d> positions,
                                                    std::vector<double> radii, double mass,
                                                    const Eigen::Vector3d& principal_moments,
                                                    int material = 0);
};

}  // namespace trackbed::granular
