// trackbed::core's VTK XML appended data block: the bytes and the DataArray lines it
// must give, written out by hand (VTK's raw appended layout with UInt64 headers).
#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "trackbed/core/vtk_appended.hpp"

namespace tc = trackbed::core;

TEST(VtkAppendedData, EachArrayIsItsByteCountThenItsBytes) {
  tc::VtkAppendedData data;
  const double x[3] = {1.0, -2.5, 3.25};
  const std::int32_t id[2] = {7, -1};
  EXPECT_EQ(data.add(x, 3), 0u);
  EXPECT_EQ(data.add(id, 2), 8u + 24u);
  EXPECT_EQ(data.add<double>(nullptr, 0), 8u + 24u + 8u + 8u);  // an empty array: its header
  const std::string_view b = data.bytes();
  ASSERT_EQ(b.size(), 8u + 24u + 8u + 8u + 8u);
  std::uint64_t n = 0;
  std::memcpy(&n, b.data(), 8);
  EXPECT_EQ(n, 24u);
  EXPECT_EQ(std::memcmp(b.data() + 8, x, 24), 0);
  std::memcpy(&n, b.data() + 32, 8);
  EXPECT_EQ(n, 8u);
  EXPECT_EQ(std::memcmp(b.data() + 40, id, 8), 0);
  std::memcpy(&n, b.data() + 48, 8);
  EXPECT_EQ(n, 0u);
}

TEST(VtkAppendedData, DataArrayLineNamesTypeComponentsAndOffset) {
  tc::VtkAppendedData data;
  const double v[6] = {0, 1, 2, 3, 4, 5};
  const std::int64_t c[2] = {0, 1};
  const std::uint8_t t[1] = {25};
  EXPECT_EQ(data.array("  ", "velocity", 3, v, 6),
            "  <DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" "
            "format=\"appended\" offset=\"0\"/>\n");
  // No name, no component count: the attributes are left out; names are escaped.
  EXPECT_EQ(data.array("", "", 3, v, 3),
            "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"appended\" "
            "offset=\"56\"/>\n");
  EXPECT_EQ(data.array("", "a<b", 0, c, 2),
            "<DataArray type=\"Int64\" Name=\"a&lt;b\" format=\"appended\" offset=\"88\"/>\n");
  EXPECT_EQ(data.array("", "types", 0, t, 1),
            "<DataArray type=\"UInt8\" Name=\"types\" format=\"appended\" offset=\"112\"/>\n");
  EXPECT_EQ(data.bytes().size(), 121u);
  EXPECT_EQ(tc::vtk_type_name<std::int32_t>(), "Int32");
}

TEST(VtkAppendedData, FileStartDeclaresTheHostByteOrder) {
  const std::string order =
      std::endian::native == std::endian::little ? "LittleEndian" : "BigEndian";
  EXPECT_EQ(tc::vtk_file_start("PolyData"),
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"" +
                order + "\" header_type=\"UInt64\">\n");
}
