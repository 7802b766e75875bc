#include "trackbed/continuum/vtu.hpp"

#include "trackbed/core/atomic_file.hpp"
#include "trackbed/core/text_escape.hpp"
#include "trackbed/core/vtk_appended.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace trackbed::continuum {
namespace {

void check_fields(std::span<const VtuField> fields, std::size_t count, const char* where) {
  std::set<std::string> names;
  for (const VtuField& f : fields) {
    if (f.name.empty())
      throw std::invalid_argument(fmt::format("vtu: a {} field has an empty name; name it", where));
    if (!names.insert(f.name).second)
      throw std::invalid_argument(
          fmt::format("vtu: {} field '{}' is given twice; give each field once", where, f.name));
    const auto nc = static_cast<std::size_t>(f.kind);
    if (f.values.size() != count * nc)
      throw std::invalid_argument(
          fmt::format("vtu: {} field '{}' has {} values but needs {} ({} {}s x {} components)",
                      where, f.name, f.values.size(), count * nc, count, where, nc));
  }
}

/// Indentation of a DataArray element in the .vtu.
constexpr std::string_view kArrayIndent = "        ";

void field_headers(std::string& xml, std::span<const VtuField> fields,
                   core::VtkAppendedData& data) {
  for (const VtuField& f : fields)
    xml += data.array(kArrayIndent, f.name, static_cast<int>(f.kind), f.values.data(),
                      f.values.size());
}

}  // namespace

VtuField scalar_field(std::string name, std::span<const double> values) {
  return {std::move(name), VtuFieldKind::kScalar,
          std::vector<double>(values.begin(), values.end())};
}

VtuField vector_field(std::string name, std::span<const Eigen::Vector3d> values) {
  VtuField f{std::move(name), VtuFieldKind::kVector, {}};
  f.values.reserve(3 * values.size());
  for (const auto& v : values) f.values.insert(f.values.end(), {v.x(), v.y(), v.z()});
  return f;
}

VtuField vector_field_from_dofs(std::string name, const Eigen::VectorXd& dofs) {
  if (dofs.size() % 3 != 0)
    throw std::invalid_argument(fmt::format(
        "vtu: DOF vector for '{}' has {} entries, not a multiple of 3 (3 DOFs per node)", name,
        dofs.size()));
  return {std::move(name), VtuFieldKind::kVector,
          std::vector<double>(dofs.data(), dofs.data() + dofs.size())};
}

VtuField symmetric_tensor_field(std::string name,
                                std::span<const Eigen::Matrix<double, 6, 1>> voigt,
                                bool engineering_shear) {
  VtuField f{std::move(name), VtuFieldKind::kSymmetricTensor, {}};
  f.values.reserve(6 * voigt.size());
  const double s = engineering_shear ? 0.5 : 1.0;
  for (const auto& v : voigt)
    f.values.insert(f.values.end(), {v[0], v[1], v[2], s * v[3], s * v[4], s * v[5]});
  return f;
}

void write_vtu(const std::filesystem::path& path, const Mesh& mesh,
               std::span<const VtuField> point_data, std::span<const VtuField> cell_data) {
  const std::size_t np = mesh.nodes.size(), nc = mesh.elements.size();
  check_fields(point_data, np, "point");
  check_fields(cell_data, nc, "cell");
  for (const VtuField& f : cell_data)
    if (f.name == "block")
      throw std::invalid_argument(
          "vtu: cell field name 'block' is reserved for the element blocks; rename the field");
  if (mesh.element_block.size() != nc)
    throw std::invalid_argument("vtu: element_block must have one entry per element");

  core::VtkAppendedData data;
  std::string xml = core::vtk_file_start("UnstructuredGrid");
  xml += "  <UnstructuredGrid>\n";
  xml += fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", np, nc);

  xml += "      <PointData>\n";
  field_headers(xml, point_data, data);
  xml += "      </PointData>\n      <CellData>\n";
  field_headers(xml, cell_data, data);
  {
    std::vector<std::int32_t> block(mesh.element_block.begin(), mesh.element_block.end());
    xml += data.array(kArrayIndent, "block", 0, block.data(), block.size());
  }
  xml += "      </CellData>\n      <Points>\n";
  {
    std::vector<double> xyz;
    xyz.reserve(3 * np);
    for (const auto& x : mesh.nodes) xyz.insert(xyz.end(), {x.x(), x.y(), x.z()});
    xml += data.array(kArrayIndent, "", 3, xyz.data(), xyz.size());
  }
  xml += "      </Points>\n      <Cells>\n";
  {
    std::vector<std::int64_t> conn;
    conn.reserve(20 * nc);
    for (const auto& e : mesh.elements)
      for (auto n : e) {
        if (n < 0 || static_cast<std::size_t>(n) >= np)
          throw std::invalid_argument(
              fmt::format("vtu: element {} references node {} of {} (run validate_mesh)",
                          conn.size() / 20, n, np));
        conn.push_back(n);
      }
    std::vector<std::int64_t> offsets(nc);
    for (std::size_t e = 0; e < nc; ++e) offsets[e] = static_cast<std::int64_t>(20 * (e + 1));
    const std::vector<std::uint8_t> types(nc, 25);  // VTK_QUADRATIC_HEXAHEDRON
    xml += data.array(kArrayIndent, "connectivity", 0, conn.data(), conn.size());
    xml += data.array(kArrayIndent, "offsets", 0, offsets.data(), offsets.size());
    xml += data.array(kArrayIndent, "types", 0, types.data(), types.size());
  }
  xml += "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n";
  xml += "  <AppendedData encoding=\"raw\">\n   _";

  const std::string tail = "\n  </AppendedData>\n</VTKFile>\n";
  core::write_file_atomically(path, {xml, data.bytes(), tail});
}

PvdCollection::PvdCollection(std::filesystem::path pvd_path) : path_(std::move(pvd_path)) {}

void PvdCollection::add(double time, const std::filesystem::path& vtu_path) {
  if (!std::isfinite(time))
    throw std::invalid_argument(fmt::format("pvd: time {} is not finite", time));
  if (!entries_.empty() && time < entries_.back().time)
    throw std::invalid_argument(
        fmt::format("pvd: time {} s comes before the previous step's {} s; add steps in time order",
                    time, entries_.back().time));
  const auto base = path_.parent_path().empty() ? std::filesystem::path(".") : path_.parent_path();
  std::filesystem::path rel = vtu_path;
  if (vtu_path.is_absolute() || !path_.parent_path().empty())
    rel = std::filesystem::proximate(vtu_path, base);
  entries_.push_back({time, rel.generic_string()});
  write();
}

std::filesystem::path PvdCollection::write_step(double time, const Mesh& mesh,
                                                std::span<const VtuField> point_data,
                                                std::span<const VtuField> cell_data) {
  const auto file =
      path_.parent_path() / fmt::format("{}_{:06d}.vtu", path_.stem().string(), entries_.size());
  write_vtu(file, mesh, point_data, cell_data);
  add(time, file);
  return file;
}

void PvdCollection::write() const {
  std::string xml =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
  for (const Entry& e : entries_)
    xml += fmt::format("    <DataSet timestep=\"{}\" part=\"0\" file=\"{}\"/>\n", e.time,
                       core::xml_escape(e.file));
  xml += "  </Collection>\n</VTKFile>\n";
  core::write_file_atomically(path_, {xml});
}

void PvdCollection::restore(std::size_t count) {
  entries_.clear();
  if (count == 0) {
    write();
    return;
  }
  std::ifstream in(path_, std::ios::binary);
  if (!in)
    throw std::runtime_error(fmt::format(
        "resume: '{}' is missing, but the checkpoint was written after {} frames; the output "
        "folder does not belong to this checkpoint: run without --resume",
        path_.string(), count));
  std::string line;
  int line_no = 0;
  while (entries_.size() < count && std::getline(in, line)) {
    ++line_no;
    if (line.find("<DataSet") == std::string::npos) continue;
    const auto attribute = [&](const std::string& name) {
      const std::string key = name + "=\"";
      const auto from = line.find(key);
      const auto to = from == std::string::npos ? from : line.find('"', from + key.size());
      if (to == std::string::npos)
        throw std::runtime_error(fmt::format(
            "resume: '{}' line {}: a DataSet without its {} attribute; the file is damaged: run "
            "without --resume",
            path_.string(), line_no, name));
      return line.substr(from + key.size(), to - from - key.size());
    };
    const std::string t = attribute("timestep");
    char* end = nullptr;
    const double time = std::strtod(t.c_str(), &end);
    if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(time))
      throw std::runtime_error(fmt::format(
          "resume: '{}' line {}: timestep \"{}\" is not a number; the file is damaged: run "
          "without --resume",
          path_.string(), line_no, t));
    entries_.push_back({time, core::xml_unescape(attribute("file"))});
  }
  if (entries_.size() < count)
    throw std::runtime_error(fmt::format(
        "resume: '{}' lists {} frames, but the checkpoint was written after {}; the output folder "
        "does not belong to this checkpoint: run without --resume",
        path_.string(), entries_.size(), count));
  write();
}

}  // namespace trackbed::continuum
