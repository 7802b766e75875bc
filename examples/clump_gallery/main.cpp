// clump_gallery: ballast stones grown inside random convex polyhedra
// (DESIGN.md §3.1). Generates K stones from the EN 13450 31.5/50 grading,
// writes them for ParaView and prints the quality table.
//
//   clump_gallery [count=12] [spheres=6] [out_dir=.] [seed=1]
//   clump_gallery --slice [out_dir=.] [youngs_modulus=5e9] [threads=0]
//
// --slice packs the reference ballast slice of DESIGN.md §6 (100 templates,
// EN 13450 31.5/50 with the reference-model size calibration
// ShapeStatistics::reference_model(), periodic y, plane floor at z = 0, the
// real stone E = 5e9 Pa by default) and writes ballast_slice_spheres.txt
// ("x y z r clump" per sphere) for tools/plot_clumps.py, plus the report.
//
// Output: clump_spheres.vtp (sphere centres as points with "radius" and
// "clump" arrays: in ParaView use the Glyph filter, sphere glyph, scale by
// "radius", scale factor 2), clump_polyhedra.vtp (the polyhedra as polygons)
// and clump_library.txt (the template library format). The stones are laid
// out on a grid, 0.1 m apart, each in its principal frame.
#include <fmt/format.h>
#include <fmt/os.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <string>

#include <memory>

#include "trackbed/granular/ballast_pack.hpp"
#include "trackbed/granular/template_library.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

Eigen::Vector3d grid_offset(std::size_t k) {
  const double spacing = 0.1;  // [m], more than the largest stone (63 mm / 0.45)
  return {spacing * static_cast<double>(k % 4), -spacing * static_cast<double>(k / 4), 0.0};
}

// Minimal VTK XML PolyData writer (ASCII): points plus optional vertices or polygons.
void write_spheres(const std::string& path, const TemplateLibrary& lib) {
  auto out = fmt::output_file(path);
  std::size_t n = 0;
  for (const auto& s : lib.shapes) n += s.radius.size();
  out.print("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\">\n<PolyData>\n");
  out.print("<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\">\n", n, n);
  out.print("<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
  for (std::size_t k = 0; k < lib.shapes.size(); ++k)
    for (const auto& c : lib.shapes[k].centre) {
      const Eigen::Vector3d x = c + grid_offset(k);
      out.print("{} {} {}\n", x.x(), x.y(), x.z());
    }
  out.print("</DataArray></Points>\n<PointData Scalars=\"radius\">\n");
  out.print("<DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">\n");
  for (const auto& s : lib.shapes)
    for (double r : s.radius) out.print("{}\n", r);
  out.print("</DataArray>\n<DataArray type=\"Int32\" Name=\"clump\" format=\"ascii\">\n");
  for (std::size_t k = 0; k < lib.shapes.size(); ++k)
    for (std::size_t i = 0; i < lib.shapes[k].radius.size(); ++i) out.print("{}\n", k);
  out.print("</DataArray>\n</PointData>\n<Verts>\n");
  out.print("<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
  for (std::size_t i = 0; i < n; ++i) out.print("{}\n", i);
  out.print("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
  for (std::size_t i = 0; i < n; ++i) out.print("{}\n", i + 1);
  out.print("</DataArray>\n</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n");
}

void write_polyhedra(const std::string& path, const TemplateLibrary& lib) {
  auto out = fmt::output_file(path);
  std::size_t nv = 0, nf = 0;
  for (const auto& s : lib.shapes) {
    nv += s.polyhedron.vertices().size();
    nf += s.polyhedron.faces().size();
  }
  out.print("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\">\n<PolyData>\n");
  out.print("<Piece NumberOfPoints=\"{}\" NumberOfPolys=\"{}\">\n", nv, nf);
  out.print("<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
  for (std::size_t k = 0; k < lib.shapes.size(); ++k)
    for (const auto& v : lib.shapes[k].polyhedron.vertices()) {
      const Eigen::Vector3d x = v + grid_offset(k);
      out.print("{} {} {}\n", x.x(), x.y(), x.z());
    }
  out.print("</DataArray></Points>\n<CellData Scalars=\"clump\">\n");
  out.print("<DataArray type=\"Int32\" Name=\"clump\" format=\"ascii\">\n");
  for (std::size_t k = 0; k < lib.shapes.size(); ++k)
    for (std::size_t f = 0; f < lib.shapes[k].polyhedron.faces().size(); ++f) out.print("{}\n", k);
  out.print("</DataArray>\n</CellData>\n<Polys>\n");
  out.print("<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
  std::size_t base = 0;
  for (const auto& s : lib.shapes) {
    for (const auto& f : s.polyhedron.faces()) {
      for (int v : f.vertices) out.print("{} ", base + static_cast<std::size_t>(v));
      out.print("\n");
    }
    base += s.polyhedron.vertices().size();
  }
  out.print("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
  std::size_t off = 0;
  for (const auto& s : lib.shapes)
    for (const auto& f : s.polyhedron.faces()) {
      off += f.vertices.size();
      out.print("{}\n", off);
    }
  out.print("</DataArray>\n</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
}

void print_library_statistics(const TemplateLibrary& lib) {
  double volume = 0.0, ratio = 0.0, protrusion = 0.0, d_min = 1e9;
  for (const auto& s : lib.shapes) {
    volume += s.volume;
    ratio += s.quality.volume_ratio;
    protrusion = std::max(protrusion, s.quality.relative_protrusion);
    for (double r : s.radius) d_min = std::min(d_min, 2.0 * r);
  }
  const auto k = static_cast<double>(lib.shapes.size());
  fmt::print(
      "{} templates: {:.2f} spheres per clump, mean sphere diameter {:.1f} mm (smallest {:.1f} "
      "mm), mean clump volume {:.3e} m^3, mean clump/polyhedron volume {:.3f}, largest "
      "protrusion / c {:.1e}\n",
      lib.shapes.size(), lib.mean_spheres(), 1e3 * lib.mean_sphere_diameter(), 1e3 * d_min,
      volume / k, ratio / k, protrusion);
}

int pack_slice(const std::string& dir, double youngs_modulus, int threads) {
  // Created first: the pour takes minutes, and its result must not be lost to
  // a missing output folder.
  std::filesystem::create_directories(dir);
  const SieveGradation grading = SieveGradation::en13450_31_5_50();
  const TemplateLibrary lib = generate_template_library(
      100, grading, ShapeStatistics::reference_model(), ClumpGenerationParams{}, 1);
  print_library_statistics(lib);
  spdlog::set_level(spdlog::level::debug);  // pour progress every 0.1 s simulated
  BallastPackParams p;
  p.stone.youngs_modulus = youngs_modulus;
  p.boundary_material = p.stone;
  p.threads = threads;
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  const BallastPack pack = pack_ballast(lib, grading, PackRegion::reference_slice(), floor, p);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const double cpu = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  fmt::print("pour + settle: {:.1f} s wall, {:.1f} s CPU (all threads)\n", wall, cpu);
  const auto& r = pack.report;
  fmt::print(
      "reference slice: {} clumps, {} spheres ({:.2f} per clump), {:.1f} kg, porosity {:.3f} "
      "(inside the profile {:.3f}), coordination {:.2f}\n"
      "poured {}, settled {}, {:.3f} s simulated in {} steps of {:.3g} s, floor reaction / "
      "weight {:.4f}, max overlap / radius {:.4f}\n",
      r.clumps, r.spheres, static_cast<double>(r.spheres) / r.clumps, r.mass, r.porosity,
      r.profile_porosity, r.coordination_number, r.poured_clumps, r.settled, r.simulated_time,
      r.steps, r.time_step, -r.floor_reaction.z() / r.weight, r.max_overlap_ratio);
  for (std::size_t k = 0; k < r.sieve.size(); ++k)
    fmt::print("sieve {:5.1f} mm: passing {:5.1f} % (target {:5.1f} %)\n", 1e3 * r.sieve[k],
               100.0 * r.passing[k], 100.0 * r.target_passing[k]);
  auto out = fmt::output_file(dir + "/ballast_slice_spheres.txt");
  for (std::size_t c = 0; c < pack.clumps.size(); ++c) {
    const auto& pc = pack.clumps[c];
    const auto& t = pack.templates[static_cast<std::size_t>(pc.template_id)];
    for (std::size_t s = 0; s < t.size(); ++s) {
      const Eigen::Vector3d x = pc.position + pc.orientation * t.positions[s];
      out.print("{} {} {} {} {}\n", x.x(), x.y(), x.z(), t.radii[s], c);
    }
  }
  fmt::print("wrote {}/ballast_slice_spheres.txt\n", dir);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--slice") {
    return pack_slice(argc > 2 ? argv[2] : ".", argc > 3 ? std::atof(argv[3]) : 5e9,
                      argc > 4 ? std::atoi(argv[4]) : 0);
  }
  const int count = argc > 1 ? std::atoi(argv[1]) : 12;
  const int spheres = argc > 2 ? std::atoi(argv[2]) : 6;
  const std::string dir = argc > 3 ? argv[3] : ".";
  const auto seed = static_cast<std::uint64_t>(argc > 4 ? std::atoll(argv[4]) : 1);
  if (count < 1 || spheres < 1) {
    fmt::print(stderr, "usage: clump_gallery [count>=1] [spheres>=1] [out_dir] [seed]\n");
    return 2;
  }
  std::filesystem::create_directories(dir);
  ClumpGenerationParams params;
  params.growth.target_spheres = spheres;
  const SieveGradation grading = SieveGradation::en13450_31_5_50();
  const TemplateLibrary lib =
      generate_template_library(count, grading, ShapeStatistics{}, params, seed);

  fmt::print("Ballast stones from {} (N = {} spheres requested)\n", grading.name(), spheres);
  fmt::print("{:>3} {:>6} {:>18} {:>18} {:>3} {:>6} {:>9} {:>5} {:>7} {:>7}\n", "#", "sieve",
             "a b c [mm]", "extents [mm]", "n", "V/Vp", "protr[mm]", "drop", "dV[%]", "conv");
  for (std::size_t k = 0; k < lib.shapes.size(); ++k) {
    const auto& s = lib.shapes[k];
    const auto& q = s.quality;
    fmt::print(
        "{:>3} {:>6.1f} {:>5.1f} {:>5.1f} {:>5.1f}  {:>5.1f} {:>5.1f} {:>5.1f} {:>3} {:>6.3f} "
        "{:>9.2e} "
        "{:>5} {:>7.2f} {:>7}\n",
        k, 1e3 * s.sieve_size, 1e3 * q.dims.x(), 1e3 * q.dims.y(), 1e3 * q.dims.z(),
        1e3 * q.principal_extent.x(), 1e3 * q.principal_extent.y(), 1e3 * q.principal_extent.z(),
        q.spheres, q.volume_ratio, 1e3 * q.max_protrusion, q.dropped_spheres,
        100.0 * q.dropped_volume_fraction, q.converged ? "yes" : "no");
  }
  print_library_statistics(lib);
  write_spheres(dir + "/clump_spheres.vtp", lib);
  write_polyhedra(dir + "/clump_polyhedra.vtp", lib);
  lib.save(dir + "/clump_library.txt");
  fmt::print("wrote {0}/clump_spheres.vtp, {0}/clump_polyhedra.vtp, {0}/clump_library.txt\n", dir);
  return 0;
}
