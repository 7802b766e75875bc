#pragma once
/// \file
/// ParaView output: VTK XML UnstructuredGrid (.vtu) files of a hex20 mesh with
/// point and cell fields, and .pvd collections for time series.
///
/// Cells are VTK_QUADRATIC_HEXAHEDRON (type 25), whose node order is that of
/// mesh.hpp, so connectivity is written as is. Data are binary, in one raw
/// appended block (little-endian, UInt64 size headers): Float64 points and
/// fields, Int64 connectivity and offsets, UInt8 cell types; every mesh
/// element block is also written as the Int32 cell field "block".

#include "trackbed/continuum/mesh.hpp"

#include <Eigen/Core>

#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace trackbed::continuum {

/// How many components a field has per point or cell.
enum class VtuFieldKind {
  kScalar = 1,           ///< one value
  kVector = 3,           ///< x, y, z
  kSymmetricTensor = 6,  ///< xx, yy, zz, xy, yz, xz (VTK's order = material.hpp's Voigt order)
};

/// One named field: values[i * components + c] is component c of point (or
/// cell) i, in the SI unit of the quantity (e.g. m for displacement, Pa for
/// stress).
struct VtuField {
  std::string name;                           ///< array name shown by ParaView
  VtuFieldKind kind = VtuFieldKind::kScalar;  ///< number of components
  std::vector<double> values;                 ///< size = count * components
};

/// A scalar field from one value per point or cell.
[[nodiscard]] VtuField scalar_field(std::string name, std::span<const double> values);
/// A vector field from one 3-vector per point or cell.
[[nodiscard]] VtuField vector_field(std::string name, std::span<const Eigen::Vector3d> values);
/// A vector field from a DOF vector laid out [u0x, u0y, u0z, u1x, ...]
/// (3 per node), e.g. a displacement or velocity solution.
[[nodiscard]] VtuField vector_field_from_dofs(std::string name, const Eigen::VectorXd& dofs);
/// A symmetric tensor field from Voigt 6-vectors [xx, yy, zz, xy, yz, xz].
/// With engineering_shear (strains whose shear entries are gamma = 2 eps_ij)
/// the shear entries are halved to give the tensor components.
[[nodiscard]] VtuField symmetric_tensor_field(std::string name,
                                              std::span<const Eigen::Matrix<double, 6, 1>> voigt,
                                              bool engineering_shear = false);

/// Writes `mesh` (reference coordinates) with the given fields as a .vtu
/// file. point_data fields have one entry per node, cell_data one per element.
/// Throws std::invalid_argument naming a field whose size does not match or
/// whose name is empty or repeated, and std::runtime_error naming the file if
/// it cannot be written (a partly written file is removed).
void write_vtu(const std::filesystem::path& path, const Mesh& mesh,
               std::span<const VtuField> point_data = {}, std::span<const VtuField> cell_data = {});

/// A ParaView collection (.pvd) of VTK XML files (.vtu, .vtp, ...) indexed by
/// time, for animations: the one collection class of every trackbed output.
/// Each add() rewrites the .pvd (atomically: a temporary file, then a rename),
/// so a partial series is viewable while a simulation runs.
class PvdCollection {
 public:
  /// The collection file to (re)write, e.g. "out/embankment.pvd".
  explicit PvdCollection(std::filesystem::path pvd_path);

  /// Resume: reads the .pvd an earlier run segment wrote and keeps its first
  /// `count` entries (the frames written before its checkpoint), then rewrites
  /// it; with count 0 the collection starts empty (the file need not exist).
  /// Throws std::runtime_error naming the file if it is missing, unreadable or
  /// lists fewer than `count` entries (an output folder that does not belong
  /// to the checkpoint).
  void restore(std::size_t count);

  /// Records that `vtu_path` holds the state at `time` [s] and rewrites the
  /// .pvd; the file is referenced relative to the .pvd's directory. Times must
  /// not decrease (std::invalid_argument otherwise).
  void add(double time, const std::filesystem::path& vtu_path);

  /// Convenience: writes `<stem>_<index>.vtu` beside the .pvd (index counts
  /// from 0, six digits) with write_vtu() and add()s it; returns its path.
  std::filesystem::path write_step(double time, const Mesh& mesh,
                                   std::span<const VtuField> point_data = {},
                                   std::span<const VtuField> cell_data = {});

  /// Number of recorded time steps.
  [[nodiscard]] std::size_t size() const { return entries_.size(); }
  /// Time [s] of entry i (i < size()).
  [[nodiscard]] double time(std::size_t i) const { return entries_.at(i).time; }
  /// File of entry i, relative to the .pvd's folder (i < size()).
  [[nodiscard]] const std::string& file(std::size_t i) const { return entries_.at(i).file; }

 private:
  void write() const;
  struct Entry {
    double time;
    std::string file;
  };
  std::filesystem::path path_;
  std::vector<Entry> entries_;
};

}  // namespace trackbed::continuum
