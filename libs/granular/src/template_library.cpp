#include "trackbed/granular/template_library.hpp"

#include "trackbed/core/atomic_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <exception>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace trackbed::granular {

void TemplateLibrary::save(const std::string& path) const {
  std::ostringstream out;
  // {} formats a double in the shortest representation that reads back exactly.
  out << fmt::format("trackbed-clump-library {}\n", kTemplateLibraryVersion);
  out << "# sphere-clump ballast stones in their principal frames, SI units\n";
  out << fmt::format("shapes {}\n", shapes.size());
  for (const auto& s : shapes) {
    const auto& q = s.quality;
    out << fmt::format("shape {} {} {} {} {} {} {} {} {} {}\n", s.centre.size(), s.sieve_size,
                       s.volume, s.volume_error, s.inertia_per_density.x(),
                       s.inertia_per_density.y(), s.inertia_per_density.z(), q.dims.x(), q.dims.y(),
                       q.dims.z());
    for (std::size_t i = 0; i < s.centre.size(); ++i) {
      out << fmt::format("s {} {} {} {}\n", s.centre[i].x(), s.centre[i].y(), s.centre[i].z(),
                         s.radius[i]);
    }
    const auto& pv = s.polyhedron.vertices();
    const auto& pf = s.polyhedron.faces();
    out << fmt::format("poly {} {}\n", pv.size(), pf.size());
    for (const auto& v : pv) out << fmt::format("v {} {} {}\n", v.x(), v.y(), v.z());
    for (const auto& f : pf) {
      out << "f " << f.vertices.size();
      for (int k : f.vertices) out << ' ' << k;
      out << '\n';
    }
    out << fmt::format("quality {} {} {} {} {} {} {}\n", q.volume_ratio, q.max_protrusion,
                       q.converged ? 1 : 0, q.cycles, q.dropped_spheres, q.dropped_volume_fraction,
                       q.dropped_inertia_change);
    out << "end\n";
  }
  // Atomically: a library is a cache that later runs read back, so a failed write
  // must leave the previous file or none.
  core::write_file_atomically(path, {out.str()});
}

namespace {

// Line reader with positions for error messages.
class Reader {
 public:
  Reader(std::istream& in, std::string path) : in_(in), path_(std::move(path)) {}

  // Next non-comment line split into words; `what` names the expected record.
  std::vector<std::string> next(const char* what) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_no_;
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      std::vector<std::string> words;
      for (std::string w; ss >> w;) words.push_back(w);
      if (!words.empty()) return words;
    }
    fail(fmt::format("unexpected end of file, expected a '{}' record", what));
  }

  std::vector<std::string> expect(const char* key, std::size_t words) {
    auto w = next(key);
    if (w[0] != key || w.size() != words) {
      fail(fmt::format("expected a '{}' record with {} fields, got '{}' with {}", key, words - 1,
                       w[0], w.size() - 1));
    }
    return w;
  }

  double number(const std::string& s) {
    double v = 0.0;
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size()) fail(fmt::format("'{}' is not a number", s));
    return v;
  }
  long integer(const std::string& s) {
    long v = 0;
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size() || v < 0)
      fail(fmt::format("'{}' is not a non-negative integer", s));
    return v;
  }

  [[noreturn]] void fail(const std::string& msg) const {
    throw std::runtime_error(fmt::format("TemplateLibrary::load: {}:{}: {}", path_, line_no_, msg));
  }

 private:
  std::istream& in_;
  std::string path_;
  int line_no_ = 0;
};

}  // namespace

TemplateLibrary TemplateLibrary::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error(
        fmt::format("TemplateLibrary::load: cannot open '{}' (does the file exist?)", path));
  }
  Reader r(in, path);
  auto head = r.next("trackbed-clump-library");
  if (head.size() != 2 || head[0] != "trackbed-clump-library") {
    r.fail("not a trackbed clump library (first line must be 'trackbed-clump-library 1')");
  }
  if (r.integer(head[1]) != kTemplateLibraryVersion) {
    r.fail(fmt::format("format version {} is not supported (this build reads version {})", head[1],
                       kTemplateLibraryVersion));
  }
  const long k = r.integer(r.expect("shapes", 2)[1]);
  TemplateLibrary lib;
  for (long s = 0; s < k; ++s) {
    const auto h = r.expect("shape", 11);
    ClumpShape shape;
    const long ns = r.integer(h[1]);
    shape.sieve_size = r.number(h[2]);
    shape.volume = r.number(h[3]);
    shape.volume_error = r.number(h[4]);
    shape.inertia_per_density = {r.number(h[5]), r.number(h[6]), r.number(h[7])};
    shape.quality.dims = {r.number(h[8]), r.number(h[9]), r.number(h[10])};
    for (long i = 0; i < ns; ++i) {
      const auto w = r.expect("s", 5);
      shape.centre.emplace_back(r.number(w[1]), r.number(w[2]), r.number(w[3]));
      shape.radius.push_back(r.number(w[4]));
      if (!(shape.radius.back() > 0.0)) r.fail("sphere radius must be positive");
    }
    const auto ph = r.expect("poly", 3);
    const long nv = r.integer(ph[1]), nf = r.integer(ph[2]);
    std::vector<Eigen::Vector3d> verts;
    for (long i = 0; i < nv; ++i) {
      const auto w = r.expect("v", 4);
      verts.emplace_back(r.number(w[1]), r.number(w[2]), r.number(w[3]));
    }
    for (long i = 0; i < nf; ++i) {
      const auto w = r.next("f");
      if (w[0] != "f" || w.size() < 2 || w.size() != static_cast<std::size_t>(r.integer(w[1])) + 2)
        r.fail("expected 'f K i0 ... i(K-1)'");
      for (std::size_t j = 2; j < w.size(); ++j)
        if (r.integer(w[j]) >= nv) r.fail("face vertex index out of range");
    }
    // The polyhedron is rebuilt from its vertices (the hull of a convex
    // polygon's vertices is that polyhedron); faces were listed for readers.
    if (nv >= 4) shape.polyhedron = ConvexPolyhedron::hull(verts);
    const auto q = r.expect("quality", 8);
    shape.quality.volume_ratio = r.number(q[1]);
    shape.quality.max_protrusion = r.number(q[2]);
    shape.quality.converged = r.integer(q[3]) != 0;
    shape.quality.cycles = static_cast<int>(r.integer(q[4]));
    shape.quality.dropped_spheres = static_cast<int>(r.integer(q[5]));
    shape.quality.dropped_volume_fraction = r.number(q[6]);
    shape.quality.dropped_inertia_change = r.number(q[7]);
    shape.quality.spheres = static_cast<int>(ns);
    shape.quality.relative_protrusion =
        shape.quality.dims.z() > 0.0 ? shape.quality.max_protrusion / shape.quality.dims.z() : 0.0;
    r.expect("end", 1);
    // Principal extents are derived data: recompute.
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    for (std::size_t i = 0; i < shape.centre.size(); ++i) {
      lo = lo.cwiseMin(shape.centre[i] - Eigen::Vector3d::Constant(shape.radius[i]));
      hi = hi.cwiseMax(shape.centre[i] + Eigen::Vector3d::Constant(shape.radius[i]));
    }
    if (!shape.centre.empty()) {
      Eigen::Vector3d ext = hi - lo;
      std::sort(ext.data(), ext.data() + 3, std::greater<>());
      shape.quality.principal_extent = ext;
    }
    lib.shapes.push_back(std::move(shape));
  }
  return lib;
}

double TemplateLibrary::mean_spheres() const {
  if (shapes.empty()) return 0.0;
  std::size_t n = 0;
  for (const auto& s : shapes) n += s.radius.size();
  return static_cast<double>(n) / static_cast<double>(shapes.size());
}

double TemplateLibrary::mean_sphere_diameter() const {
  double sum = 0.0;
  std::size_t n = 0;
  for (const auto& s : shapes) {
    for (double r : s.radius) sum += 2.0 * r;
    n += s.radius.size();
  }
  return n == 0 ? 0.0 : sum / static_cast<double>(n);
}

TemplateLibrary generate_template_library(int count, const SieveGradation& gradation,
                                          const ShapeStatistics& stats,
                                          const ClumpGenerationParams& params, std::uint64_t seed) {
  if (count < 0) {
    throw std::invalid_argument(
        fmt::format("generate_template_library: count = {} must be >= 0", count));
  }
  TemplateLibrary lib;
  lib.shapes.resize(static_cast<std::size_t>(count));
  // Each stone is independent and seeded by its index: deterministic for any
  // thread count. The inner mass-property integration then runs serially.
  // An exception must not leave an OpenMP region: keep the first and rethrow.
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(count));
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < count; ++k) {
    try {
      ShapeRandom rng(ShapeRandom::child_seed(seed, static_cast<std::uint64_t>(k)));
      const double sieve = gradation.sample_size(rng);
      const Eigen::Vector3d dims = stats.sample_dimensions(sieve, rng);
      ClumpShape shape = generate_clump(dims, params, rng);
      shape.sieve_size = sieve;
      lib.shapes[static_cast<std::size_t>(k)] = std::move(shape);
    } catch (...) {
      errors[static_cast<std::size_t>(k)] = std::current_exception();
    }
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return lib;
}

ClumpTemplate to_clump_template(const ClumpShape& shape, double density, int material) {
  if (!(density > 0.0)) {
    throw std::invalid_argument(
        fmt::format("to_clump_template: density must be positive, got {} kg/m^3", density));
  }
  ClumpTemplate t =
      ClumpTemplate::from_principal(shape.centre, shape.radius, density * shape.volume,
                                    density * shape.inertia_per_density, material);
  t.name = fmt::format("stone {:.1f} mm", 1e3 * shape.sieve_size);
  return t;
}

}  // namespace trackbed::granular
