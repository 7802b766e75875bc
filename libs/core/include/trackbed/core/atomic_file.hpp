#pragma once
/// \file
/// The atomic file write of every result, cache and checkpoint file: a temporary file
/// `path`.tmp in the same folder, written, flushed and closed with every step checked,
/// then renamed over `path`. A reader (a viewer, the next run, a resumed run) never
/// sees half a file, and a failed write leaves the previous file as it was.

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

namespace trackbed::core {

/// A file that could not be written atomically; what() names the file, the step that
/// failed with the system's reason ("No space left on device"), and that the previous
/// content was kept.
class FileWriteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace atomic_file_detail {
/// The pieces joined (appended one by one: GCC 12 sees a false -Wrestrict overlap in
/// chains of std::string operator+).
inline std::string join(std::initializer_list<std::string_view> pieces) {
  std::string s;
  for (std::string_view p : pieces) s.append(p);
  return s;
}
/// The system's reason for the last failed call ("No space left on device").
inline std::string last_error() { return errno != 0 ? std::strerror(errno) : "unknown error"; }
}  // namespace atomic_file_detail

/// Writes the concatenation of `pieces` to `path` atomically (see the file comment).
/// On any failure the temporary file is removed, `path` keeps its previous content (or
/// stays absent), and FileWriteError is thrown.
inline void write_file_atomically(const std::filesystem::path& path,
                                  std::initializer_list<std::string_view> pieces) {
  using atomic_file_detail::join;
  using atomic_file_detail::last_error;
  const std::filesystem::path tmp = path.string() + ".tmp";
  const std::string file = join({"'", path.string(), "'"}),
                    temporary = join({"'", tmp.string(), "'"});
  errno = 0;
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) {
    throw FileWriteError(join({"cannot write ", file, ": cannot create ", temporary, ": ",
                               last_error(), "; ", file, " is unchanged"}));
  }
  errno = 0;
  bool written = true;
  for (std::string_view p : pieces)
    written = written && std::fwrite(p.data(), 1, p.size(), f) == p.size();
  const bool flushed = written && std::fflush(f) == 0;
  const std::string why = last_error();  // before fclose, which may set errno again
  const bool closed = std::fclose(f) == 0;
  std::string failure;
  if (!written || !flushed || !closed) {
    failure =
        join({!written   ? "writing "
              : !flushed ? "flushing "
                         : "closing ",
              temporary, " failed: ", written && flushed ? last_error() : why, " (disk full?)"});
  } else {
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) failure = join({"renaming ", temporary, " over it failed: ", ec.message()});
  }
  if (!failure.empty()) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw FileWriteError(join({"cannot write ", file, ": ", failure, "; ", file,
                               " is unchanged and the temporary file was removed"}));
  }
}

}  // namespace trackbed::core
