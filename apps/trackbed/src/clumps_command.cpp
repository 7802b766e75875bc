// `trackbed clumps`: the clump generator alone (DESIGN.md §3.1).
#include "trackbed/app/output.hpp"

#include <fmt/format.h>
#include <trackbed/granular/gradation.hpp>
#include <trackbed/granular/particle_vtk.hpp>
#include <trackbed/granular/template_library.hpp>

#include <filesystem>
#include <iostream>

namespace trackbed::app {

int run_clumps_command(int count, int spheres, std::uint64_t seed, const std::string& out) {
  namespace g = trackbed::granular;
  const std::filesystem::path dir(out);
  std::filesystem::create_directories(dir);
  g::ClumpGenerationParams params;
  params.growth.target_spheres = spheres;
  const g::SieveGradation grading = g::SieveGradation::en13450_31_5_50();
  const g::TemplateLibrary lib =
      g::generate_template_library(count, grading, g::ShapeStatistics{}, params, seed);
  lib.save((dir / "clumps.txt").string());
  // All stones side by side along x, as points with radius and clump id.
  std::vector<Eigen::Vector3d> x;
  std::vector<double> r;
  std::vector<std::int32_t> id;
  double offset = 0.0;
  std::cout << fmt::format("{} ballast clumps ({}), target {} spheres each, seed {}\n", count,
                           grading.name(), spheres, seed);
  std::cout << "  #  sieve_mm  spheres  a_mm   b_mm   c_mm   vol_ratio  protrusion/c  converged\n";
  for (std::size_t k = 0; k < lib.shapes.size(); ++k) {
    const auto& sh = lib.shapes[k];
    const double br = sh.bounding_radius();
    offset += br;
    for (std::size_t i = 0; i < sh.centre.size(); ++i) {
      x.push_back(sh.centre[i] + Eigen::Vector3d(offset, 0, 0));
      r.push_back(sh.radius[i]);
      id.push_back(static_cast<std::int32_t>(k));
    }
    offset += br * 1.2;
    const auto& q = sh.quality;
    std::cout << fmt::format(
        "{:3d}  {:7.1f}  {:7d}  {:5.1f}  {:5.1f}  {:5.1f}  {:9.3f}  {:12.4f}  {}\n", k,
        sh.sieve_size * 1e3, q.spheres, q.dims[0] * 1e3, q.dims[1] * 1e3, q.dims[2] * 1e3,
        q.volume_ratio, q.relative_protrusion, q.converged ? "yes" : "no");
  }
  g::ParticleFrame f;
  f.position = x;
  f.radius = r;
  f.clump = id;
  g::write_particles_vtp(dir / "clumps.vtp", f);
  std::cout << fmt::format("mean {:.2f} spheres per clump, mean sphere diameter {:.4f} m\n",
                           lib.mean_spheres(), lib.mean_sphere_diameter());
  std::cout << fmt::format("written: {} (template library), {} (ParaView)\n",
                           (dir / "clumps.txt").string(), (dir / "clumps.vtp").string());
  return 0;
}

}  // namespace trackbed::app
