#pragma once
/// \file
/// The binary part of every VTK XML file trackbed writes (.vtu meshes of continuum,
/// .vtp particle and force-chain files of granular): the VTKFile element's opening
/// and the raw appended data block with the DataArray elements that point into it.
///
/// Layout (VTK's "appended raw" encoding with header_type="UInt64"): the block is
/// the concatenation, per array, of its size in bytes as a UInt64 and then its
/// values, in the host's byte order (which the opening declares); each DataArray
/// names its array's offset from the first byte after the block's '_' marker. The
/// caller writes the XML around the block, e.g. with write_file_atomically(path,
/// {xml, data.bytes(), tail}).

#include "trackbed/core/text_escape.hpp"

#include <bit>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

namespace trackbed::core {

/// VTK's name of the scalar type T (Float64, Int32, Int64, UInt8), so that an
/// array's declared type cannot differ from the bytes written.
template <class T>
[[nodiscard]] constexpr std::string_view vtk_type_name() {
  if constexpr (std::is_same_v<T, double>) {
    return "Float64";
  } else if constexpr (std::is_same_v<T, std::int32_t>) {
    return "Int32";
  } else if constexpr (std::is_same_v<T, std::int64_t>) {
    return "Int64";
  } else {
    static_assert(std::is_same_v<T, std::uint8_t>, "vtk_type_name: no VTK type for T");
    return "UInt8";
  }
}

/// The first two lines of a VTK XML file whose data set is `type` ("PolyData",
/// "UnstructuredGrid"): the XML declaration and the VTKFile opening (version 1.0,
/// the host's byte order, UInt64 size headers).
[[nodiscard]] inline std::string vtk_file_start(std::string_view type) {
  std::string s = "<?xml version=\"1.0\"?>\n<VTKFile type=\"";
  s.append(type);
  s += "\" version=\"1.0\" byte_order=\"";
  s += std::endian::native == std::endian::little ? "LittleEndian" : "BigEndian";
  s += "\" header_type=\"UInt64\">\n";
  return s;
}

/// The raw appended data block of a VTK XML file (see the file comment).
/// Invariant: bytes() is the concatenation of the arrays added, each preceded by
/// its UInt64 size [bytes].
class VtkAppendedData {
 public:
  /// Appends the `count` values at `data` (all components, e.g. 3 per point of a
  /// vector field) with their size header; returns the array's offset [bytes].
  /// `data` may be null when count is 0.
  template <class T>
  std::size_t add(const T* data, std::size_t count) {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::size_t offset = bytes_.size();
    const std::uint64_t n = count * sizeof(T);
    bytes_.append(reinterpret_cast<const char*>(&n), sizeof n);
    if (n != 0) {
      if (data == nullptr)
        throw std::invalid_argument("VtkAppendedData::add: no data for " + std::to_string(count) +
                                    " values; pass the array's values or count 0");
      bytes_.append(reinterpret_cast<const char*>(data), n);
    }
    return offset;
  }

  /// add()s the array and returns its DataArray element, one line:
  /// `indent`<DataArray type="T's VTK name" Name="name" NumberOfComponents="components"
  /// format="appended" offset="..."/>. An empty `name` or `components` = 0 leaves that
  /// attribute out (VTK's defaults: no name, one component); the name is XML-escaped.
  template <class T>
  std::string array(std::string_view indent, std::string_view name, int components, const T* data,
                    std::size_t count) {
    const std::size_t offset = add(data, count);
    std::string xml(indent);
    xml += "<DataArray type=\"";
    xml += vtk_type_name<T>();
    xml += '"';
    if (!name.empty()) {
      xml += " Name=\"";
      xml += xml_escape(name);
      xml += '"';
    }
    if (components != 0) {
      xml += " NumberOfComponents=\"";
      xml += std::to_string(components);
      xml += '"';
    }
    xml += " format=\"appended\" offset=\"";
    xml += std::to_string(offset);
    xml += "\"/>\n";
    return xml;
  }

  /// The block so far (without the '_' marker).
  [[nodiscard]] std::string_view bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

}  // namespace trackbed::core
