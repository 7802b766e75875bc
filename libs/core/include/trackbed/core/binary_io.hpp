#pragma once
/// \file
/// Raw-byte state I/O: the object representation of plain values, in the host's byte
/// order, to and from streams (write_raw, read_raw and their array and counted forms)
/// and byte buffers (ByteWriter, ByteReader). Every saved state of trackbed (DEM
/// engine, walls, FE integrator, DEM-FE interface, coupling driver, the program's
/// checkpoint sections) writes its numbers this way, so that a state read back is the
/// saved one bit for bit. The stream readers leave the check to the caller (the stream's
/// state after the reads), which names what it was reading.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <istream>
#include <ostream>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace trackbed::core {

/// A type whose bytes are its value, so that writing and reading them copies it:
/// trivially copyable types, and the trivially destructible standard-layout ones such
/// as Eigen's fixed-size vectors (plain arrays of scalars, though their copy
/// constructor is user-provided) and structs of them. Pointers are not.
template <class T>
concept RawBytes = !std::is_pointer_v<T> &&
                   (std::is_trivially_copyable_v<T> ||
                    (std::is_trivially_destructible_v<T> && std::is_standard_layout_v<T>));

/// Writes the `count` values at `data` as raw bytes (nothing for count = 0).
template <RawBytes T>
void write_raw_array(std::ostream& out, const T* data, std::size_t count) {
  if (count == 0) return;
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(count * sizeof(T)));
}

/// Writes the raw bytes of `v` (sizeof(T) bytes).
template <RawBytes T>
void write_raw(std::ostream& out, const T& v) {
  write_raw_array(out, &v, 1);
}

/// Writes the number of values as a std::uint64_t, then the values as raw bytes.
template <RawBytes T>
void write_counted(std::ostream& out, std::span<const T> values) {
  write_raw(out, static_cast<std::uint64_t>(values.size()));
  write_raw_array(out, values.data(), values.size());
}

/// write_counted of a vector.
template <RawBytes T>
void write_counted(std::ostream& out, const std::vector<T>& values) {
  write_counted(out, std::span<const T>(values));
}

/// Reads `count` values into `data` (which holds at least that many). On a short
/// read the stream fails; check it before using the values.
template <RawBytes T>
void read_raw_array(std::istream& in, T* data, std::size_t count) {
  if (count == 0) return;
  in.read(reinterpret_cast<char*>(data), static_cast<std::streamsize>(count * sizeof(T)));
}

/// Reads sizeof(T) bytes into `v`. On a short read the stream fails; check it.
template <RawBytes T>
void read_raw(std::istream& in, T& v) {
  read_raw_array(in, &v, 1);
}

/// Appends raw bytes of plain values to a byte buffer (the layout of write_raw).
class ByteWriter {
 public:
  /// Appends a value.
  template <RawBytes T>
  void put(const T& v) {
    append(&v, sizeof(T));
  }
  /// Appends a vector of values, with its length (as write_counted).
  template <RawBytes T>
  void put_vector(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    append(v.data(), v.size() * sizeof(T));
  }
  /// Appends a string with its length.
  void put_string(const std::string& s) {
    put<std::uint64_t>(s.size());
    append(s.data(), s.size());
  }
  /// The bytes so far.
  [[nodiscard]] const std::string& bytes() const { return bytes_; }

 private:
  void append(const void* p, std::size_t n) {
    if (n == 0) return;
    const std::size_t at = bytes_.size();
    bytes_.resize(at + n);
    std::memcpy(bytes_.data() + at, p, n);
  }
  std::string bytes_;
};

/// Reads what ByteWriter wrote; throws std::runtime_error "<what> is truncated" when
/// the data run out.
class ByteReader {
 public:
  /// Reads from `bytes` (not copied; must outlive the reader); `what` names the data
  /// in the error message.
  explicit ByteReader(const std::string& bytes, std::string_view what = "checkpoint section")
      : bytes_(bytes), what_(what) {}
  /// Reads one value.
  template <RawBytes T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(static_cast<void*>(&v), bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  /// Reads a vector.
  template <RawBytes T>
  std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    if (n > (bytes_.size() - pos_) / sizeof(T)) fail();  // (n * sizeof(T) could overflow)
    std::vector<T> v(n);
    if (n) std::memcpy(static_cast<void*>(v.data()), bytes_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return v;
  }
  /// Reads a string.
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }

 private:
  void need(std::size_t n) const {
    if (n > bytes_.size() - pos_) fail();
  }
  [[noreturn]] void fail() const { throw std::runtime_error(std::string(what_) + " is truncated"); }
  const std::string& bytes_;
  std::string_view what_;
  std::size_t pos_ = 0;
};

}  // namespace trackbed::core
