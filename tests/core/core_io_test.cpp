// trackbed::core: raw-byte I/O, the atomic file write and text escaping, each
// against the bytes or text it must give (written out by hand).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "trackbed/core/atomic_file.hpp"
#include "trackbed/core/binary_io.hpp"
#include "trackbed/core/text_escape.hpp"

namespace fs = std::filesystem;
namespace tc = trackbed::core;

namespace {

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

fs::path fresh_dir(const char* name) {
  const fs::path d = fs::temp_directory_path() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace

// write_raw is the object representation; write_counted a u64 count first; the
// stream and buffer forms give the same bytes, and read back every bit.
TEST(BinaryIo, StreamAndBufferWriteTheSameBytesAndReadThemBack) {
  const double x = -0.1;  // not exact in binary: every bit must come back
  const std::vector<std::int32_t> v{7, -1, 1 << 30};
  std::ostringstream out(std::ios::binary);
  tc::write_raw(out, x);
  tc::write_counted(out, v);
  const std::string bytes = out.str();
  ASSERT_EQ(bytes.size(), 8u + 8u + 3u * 4u);
  std::uint64_t count = 0;
  std::memcpy(&count, bytes.data() + 8, 8);
  EXPECT_EQ(count, 3u);

  tc::ByteWriter w;
  w.put(x);
  w.put_vector(v);
  EXPECT_EQ(w.bytes(), bytes);

  std::istringstream in(bytes, std::ios::binary);
  double y = 0.0;
  std::uint64_t n = 0;
  tc::read_raw(in, y);
  tc::read_raw(in, n);
  std::vector<std::int32_t> u(n);
  tc::read_raw_array(in, u.data(), u.size());
  ASSERT_TRUE(in);
  EXPECT_EQ(std::memcmp(&x, &y, sizeof x), 0);
  EXPECT_EQ(u, v);
  char extra = 0;
  tc::read_raw(in, extra);
  EXPECT_FALSE(in);  // the end: a short read fails the stream

  tc::ByteReader r(bytes);
  EXPECT_EQ(r.get<double>(), x);
  EXPECT_EQ(r.get_vector<std::int32_t>(), v);
}

// A reader that runs out (or meets a count past the end) names what it read.
TEST(BinaryIo, ByteReaderRefusesTruncatedData) {
  tc::ByteWriter w;
  w.put<std::uint64_t>(1000);  // a count with no values after it
  tc::ByteReader r(w.bytes(), "'pack.bin'");
  try {
    (void)r.get_vector<double>();
    FAIL() << "a truncated vector was read";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "'pack.bin' is truncated");
  }
  tc::ByteReader empty(w.bytes());
  (void)empty.get<std::uint64_t>();
  EXPECT_THROW((void)empty.get<char>(), std::runtime_error);
}

TEST(AtomicFile, WritesThePiecesAndLeavesNoTemporary) {
  const fs::path dir = fresh_dir("trackbed_core_atomic");
  const fs::path p = dir / "a.txt";
  tc::write_file_atomically(p, {"ab", "", "c"});
  EXPECT_EQ(read_file(p), "abc");
  tc::write_file_atomically(p, {"d"});
  EXPECT_EQ(read_file(p), "d");
  EXPECT_FALSE(fs::exists(dir / "a.txt.tmp"));
  fs::remove_all(dir);
}

// A full disk (the temporary is a link to /dev/full): the error names the
// file, the temporary and the system's reason; the old content stays and the
// temporary goes.
TEST(AtomicFile, FailedWriteKeepsTheOldFileAndRemovesTheTemporary) {
  const fs::path dir = fresh_dir("trackbed_core_atomic_full");
  const fs::path p = dir / "a.txt";
  tc::write_file_atomically(p, {"old"});
  fs::create_symlink("/dev/full", dir / "a.txt.tmp");
  try {
    tc::write_file_atomically(p, {std::string(100000, 'x')});
    FAIL() << "a write to a full disk succeeded";
  } catch (const tc::FileWriteError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot write '" + p.string() + "'"), std::string::npos) << what;
    EXPECT_NE(what.find((dir / "a.txt.tmp").string()), std::string::npos) << what;
    EXPECT_NE(what.find("No space left on device"), std::string::npos) << what;
  }
  EXPECT_EQ(read_file(p), "old");
  EXPECT_FALSE(fs::exists(fs::symlink_status(dir / "a.txt.tmp")));
  // A folder in the file's place: the rename fails, the temporary goes.
  fs::create_directories(dir / "b");
  EXPECT_THROW(tc::write_file_atomically(dir / "b", {"new"}), tc::FileWriteError);
  EXPECT_TRUE(fs::is_directory(dir / "b"));
  EXPECT_FALSE(fs::exists(dir / "b.tmp"));
  fs::remove_all(dir);
}

TEST(TextEscape, XmlEntitiesAndTheirInverse) {
  const std::string raw = "a&b<c>\"d'";
  EXPECT_EQ(tc::xml_escape(raw), "a&amp;b&lt;c&gt;&quot;d'");
  EXPECT_EQ(tc::xml_unescape(tc::xml_escape(raw)), raw);
  EXPECT_EQ(tc::xml_unescape("x &amp y &nbsp; &lt;"), "x &amp y &nbsp; <");  // unknown '&' kept
}

TEST(TextEscape, JsonQuotesBackslashesAndControlCharacters) {
  EXPECT_EQ(tc::json_escape("say \"hi\"\\\n"), "say \\\"hi\\\"\\\\\\n");
  EXPECT_EQ(tc::json_escape(std::string("\x01\t\x1f", 3)), "\\u0001\\u0009\\u001f");
  EXPECT_EQ(tc::json_escape("m\xc3\xb6rtel"), "m\xc3\xb6rtel");  // UTF-8 as it is
}
