#pragma once
// The line reader of Abaqus/CalculiX decks shared by the mesh import
// (abaqus.cpp) and the analysis deck (abaqus_deck.cpp); internal to the library.
// It reads the mesh keywords itself; with a DeckKeywords handler it is strict:
// unknown parameters of the mesh keywords are refused and every other keyword
// and its data lines go to the handler, which refuses what it does not model.
// Without one (the mesh import) the other keywords are skipped.

#include "trackbed/continuum/mesh.hpp"

#include <fmt/format.h>

#include <cctype>
#include <charconv>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <istream>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace trackbed::continuum::abaqus_detail {

inline std::string_view trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

inline std::string upper(std::string_view s) {
  std::string u(s);
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return u;
}

/// Comma-separated fields, trimmed; a trailing empty field (line ending in a
/// comma) is dropped.
inline std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    out.push_back(trim(line.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (!out.empty() && out.back().empty()) out.pop_back();
  return out;
}

inline std::optional<long long> to_int(std::string_view s) {
  long long v = 0;
  const auto* end = s.data() + s.size();
  if (s.empty()) return std::nullopt;
  const auto r = std::from_chars(s.data(), end, v);
  if (r.ec != std::errc() || r.ptr != end) return std::nullopt;
  return v;
}

inline std::optional<double> to_double(std::string_view s) {
  std::string t(s);
  for (char& c : t)
    if (c == 'd' || c == 'D') c = 'e';  // Fortran exponent
  if (!t.empty() && t.front() == '+') t.erase(0, 1);
  double v = 0;
  const auto* end = t.data() + t.size();
  const auto r = std::from_chars(t.data(), end, v);
  if (t.empty() || r.ec != std::errc() || r.ptr != end) return std::nullopt;
  return v;
}

enum class Section { kSkip, kNode, kElement, kNset, kElset, kSurface, kOther };

class DeckReader;

/// Receives the keywords a strict DeckReader does not read itself.
class DeckKeywords {
 public:
  virtual ~DeckKeywords() = default;
  /// A keyword line: `name` upper case without blanks ("SOLIDSECTION"); its
  /// parameters are reader.params().
  virtual void keyword(DeckReader& reader, const std::string& name) = 0;
  /// A data line of the last keyword given to keyword().
  virtual void data(DeckReader& reader, const std::vector<std::string_view>& fields) = 0;
  /// Called before each keyword line and at the end of the input: the data of
  /// the last keyword is complete.
  virtual void end_of_data(DeckReader& reader) = 0;
};

/// Single-pass reader of the mesh keywords of a deck (see abaqus.hpp).
class DeckReader {
 public:
  /// `handler` null: the mesh import (other keywords skipped); else strict.
  explicit DeckReader(DeckKeywords* handler = nullptr) : handler_(handler) {}

  Mesh take() {
    if (!pending_.empty())
      fail_at(pending_source_, pending_line_,
              fmt::format("element data ends after {} of its 20 nodes; give all 20 node ids",
                          pending_.size() - 1));
    return std::move(mesh_);
  }

  void read(std::istream& in, const std::string& source, const std::filesystem::path& base_dir) {
    std::string raw;
    int line_no = 0;
    section_ = Section::kSkip;
    while (std::getline(in, raw)) {
      ++line_no;
      const std::string_view line = trim(raw);
      if (line.empty() || line.starts_with("**")) continue;
      source_ = &source;
      line_ = line_no;
      if (line.front() == '*') {
        keyword(line, base_dir);
      } else {
        data(line);
      }
    }
    if (in.bad()) throw std::runtime_error(fmt::format("{}: read error", source));
  }

  /// Ends the input (the handler's last keyword is complete).
  void finish() {
    if (handler_ != nullptr) handler_->end_of_data(*this);
  }

  [[noreturn]] void fail(const std::string& msg) const { fail_at(*source_, line_, msg); }
  [[noreturn]] static void fail_at(const std::string& src, int line, const std::string& msg) {
    throw std::runtime_error(fmt::format("{}:{}: {}", src, line, msg));
  }
  /// Throws "where: msg" for a "file:line" taken earlier by where().
  [[noreturn]] static void fail_at_where(const std::string& where, const std::string& msg) {
    throw std::runtime_error(fmt::format("{}: {}", where, msg));
  }
  /// "file:line" of the line being read.
  [[nodiscard]] std::string where() const { return fmt::format("{}:{}", *source_, line_); }

  [[nodiscard]] std::optional<std::string> param(const std::string& key) const {
    const auto it = params_.find(key);
    if (it == params_.end()) return std::nullopt;
    return it->second;
  }
  /// The parameters of the current keyword line (upper-case names).
  [[nodiscard]] const std::map<std::string, std::string>& params() const { return params_; }
  /// Refuses a parameter of keyword `keyword` not in `allowed`.
  void allow_params(std::string_view keyword, std::initializer_list<std::string_view> allowed,
                    std::string_view fix) const {
    for (const auto& [k, v] : params_) {
      bool ok = false;
      for (auto a : allowed) ok = ok || k == a;
      if (!ok)
        fail(fmt::format("*{}, {} is not supported (it would change the answer); {}", keyword,
                         v.empty() ? k : k + "=" + v, fix));
    }
  }
  /// The current keyword as written (upper case, blanks kept: "SOLID SECTION").
  [[nodiscard]] const std::string& keyword_text() const { return keyword_text_; }
  /// The mesh read so far.
  [[nodiscard]] const Mesh& mesh() const { return mesh_; }
  /// The element type of each *ELEMENT block so far, upper case, with its "file:line".
  [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& element_types() const {
    return element_types_;
  }

  std::int32_t node_ref(long long id) const {
    const auto it = node_index_.find(id);
    if (it == node_index_.end())
      fail(fmt::format("node {} is not defined (yet); define it under *NODE before using it", id));
    return it->second;
  }
  std::int32_t element_ref(long long id) const {
    const auto it = element_index_.find(id);
    if (it == element_index_.end())
      fail(fmt::format("element {} is not defined (yet); define it under *ELEMENT first", id));
    return it->second;
  }

  long long int_field(std::string_view f, const char* what) const {
    const auto v = to_int(f);
    if (!v) fail(fmt::format("'{}' is not an integer {}", f, what));
    return *v;
  }

  /// Nodes (indices) of a data field: a node id or a node set name.
  std::vector<std::int32_t> nodes_of(std::string_view field) {
    std::vector<std::int32_t> out;
    if (const auto id = to_int(field)) {
      out.push_back(node_ref(*id));
    } else {
      append_named_set(out, field, true);
    }
    return out;
  }
  /// The faces of a surface (*SURFACE, NAME=) by name.
  std::vector<FaceRef> faces_of(std::string_view name) const {
    const auto it = surface_keys_.find(upper(name));
    if (it == surface_keys_.end())
      fail(fmt::format("'{}' is not a defined surface; define it by *SURFACE, NAME={} above", name,
                       name));
    return mesh_.face_sets.at(it->second);
  }
  /// Elements (indices) of a data field: an element id, an element set or block name.
  std::vector<std::int32_t> elements_of(std::string_view field) {
    std::vector<std::int32_t> out;
    if (const auto id = to_int(field)) {
      out.push_back(element_ref(*id));
    } else {
      append_named_set(out, field, false);
    }
    return out;
  }

 private:
  void keyword(std::string_view line, const std::filesystem::path& base_dir) {
    if (!pending_.empty())
      fail_at(pending_source_, pending_line_,
              fmt::format("element data ends after {} of its 20 nodes; give all 20 node ids",
                          pending_.size() - 1));
    if (handler_ != nullptr) handler_->end_of_data(*this);
    const auto fields = split_fields(line.substr(1));
    std::string name;
    for (char c : fields.empty() ? std::string_view{} : fields[0])
      if (c != ' ' && c != '\t') name.push_back(static_cast<char>(std::toupper(c)));
    keyword_text_ = upper(fields.empty() ? std::string_view{} : fields[0]);
    params_.clear();
    for (std::size_t i = 1; i < fields.size(); ++i) {
      const auto eq = fields[i].find('=');
      if (eq == std::string_view::npos) {
        params_[upper(fields[i])] = "";
      } else {
        params_[upper(trim(fields[i].substr(0, eq)))] = std::string(trim(fields[i].substr(eq + 1)));
      }
    }
    section_ = Section::kSkip;
    const bool strict = handler_ != nullptr;
    if (name == "NODE") {
      if (strict) allow_params("NODE", {"NSET"}, "give the coordinates in the global system");
      section_ = Section::kNode;
      nset_for_nodes_ =
          param("NSET") ? set_name(mesh_.node_sets, node_set_keys_, *param("NSET")) : std::string();
    } else if (name == "ELEMENT") {
      if (strict) allow_params("ELEMENT", {"TYPE", "ELSET"}, "list the elements in the deck");
      const auto type = param("TYPE");
      if (!type) fail("*ELEMENT without TYPE=; give TYPE=C3D20 or TYPE=C3D20R");
      const std::string t = upper(*type);
      if (t != "C3D20" && t != "C3D20R")
        fail(fmt::format(
            "element type {} is not supported: trackbed meshes are 20-node hexahedra (C3D20 or "
            "C3D20R); convert the mesh to second-order hexahedra",
            *type));
      element_types_.emplace_back(t, where());
      const std::string block = param("ELSET") ? *param("ELSET") : std::string("default");
      const std::string key = upper(block);
      const auto it = block_keys_.find(key);
      if (it == block_keys_.end()) {
        current_block_ = static_cast<std::int32_t>(mesh_.block_names.size());
        block_keys_[key] = current_block_;
        mesh_.block_names.push_back(block);
      } else {
        current_block_ = it->second;
      }
      section_ = Section::kElement;
    } else if (name == "NSET") {
      if (strict) allow_params("NSET", {"NSET", "GENERATE"}, "list the node ids");
      if (!param("NSET")) fail("*NSET without NSET=; name the set");
      if (param("ELSET"))
        fail("*NSET, ELSET= (nodes of an element set) is not supported; list the node ids");
      current_set_ = set_name(mesh_.node_sets, node_set_keys_, *param("NSET"));
      generate_ = param("GENERATE").has_value();
      section_ = Section::kNset;
    } else if (name == "ELSET") {
      if (strict) allow_params("ELSET", {"ELSET", "GENERATE"}, "list the element ids");
      if (!param("ELSET")) fail("*ELSET without ELSET=; name the set");
      current_set_ = set_name(mesh_.element_sets, element_set_keys_, *param("ELSET"));
      generate_ = param("GENERATE").has_value();
      section_ = Section::kElset;
    } else if (name == "SURFACE") {
      if (strict) allow_params("SURFACE", {"NAME", "TYPE"}, "list element faces S1..S6");
      if (!param("NAME")) fail("*SURFACE without NAME=; name the surface");
      if (param("TYPE") && upper(*param("TYPE")) != "ELEMENT")
        fail(fmt::format(
            "*SURFACE, TYPE={} is not supported; give an element-face surface (TYPE=ELEMENT)",
            *param("TYPE")));
      const std::string key = upper(*param("NAME"));
      const auto it = surface_keys_.find(key);
      current_set_ = it == surface_keys_.end() ? *param("NAME") : it->second;
      surface_keys_[key] = current_set_;
      mesh_.face_sets[current_set_];
      section_ = Section::kSurface;
    } else if (name == "INCLUDE") {
      if (strict) allow_params("INCLUDE", {"INPUT"}, "give the file to include");
      const auto input = param("INPUT");
      if (!input) fail("*INCLUDE without INPUT=; give the file to include");
      std::filesystem::path p(*input);
      if (p.is_relative()) p = base_dir / p;
      std::ifstream f(p);
      if (!f) fail(fmt::format("cannot open included file '{}'", p.string()));
      const std::string* saved_source = source_;
      const int saved_line = line_;
      const std::string included = p.string();
      read(f, included, p.parent_path());
      if (handler_ != nullptr) handler_->end_of_data(*this);
      source_ = saved_source;
      line_ = saved_line;
      section_ = Section::kSkip;
    } else if (strict) {
      section_ = Section::kOther;
      handler_->keyword(*this, name);
    }
  }

  /// Name under which a (case-insensitive) set is stored; creates it.
  template <class Map>
  static std::string set_name(Map& sets, std::map<std::string, std::string>& keys,
                              const std::string& name) {
    const std::string key = upper(name);
    const auto it = keys.find(key);
    if (it != keys.end()) return it->second;
    keys[key] = name;
    sets[name];
    return name;
  }

  void data(std::string_view line) {
    const auto fields = split_fields(line);
    switch (section_) {
      case Section::kSkip:
        if (handler_ != nullptr)
          fail("data line without a keyword above it; put it under its keyword");
        return;
      case Section::kOther:
        handler_->data(*this, fields);
        return;
      case Section::kNode: {
        if (fields.size() < 2 || fields.size() > 4)
          fail(fmt::format("*NODE data needs 'id, x, y, z' but has {} fields", fields.size()));
        const long long id = int_field(fields[0], "node id");
        Eigen::Vector3d x = Eigen::Vector3d::Zero();
        for (std::size_t i = 1; i < fields.size(); ++i) {
          if (fields[i].empty()) continue;  // an empty coordinate is zero (Abaqus rule)
          const auto v = to_double(fields[i]);
          if (!v)
            fail(fmt::format("'{}' is not a number (coordinate {} of node {})", fields[i], i, id));
          x[static_cast<Eigen::Index>(i - 1)] = *v;
        }
        if (!node_index_.emplace(id, static_cast<std::int32_t>(mesh_.nodes.size())).second)
          fail(fmt::format("node {} is defined twice; give each node a unique id", id));
        if (!nset_for_nodes_.empty())
          mesh_.node_sets[nset_for_nodes_].push_back(static_cast<std::int32_t>(mesh_.nodes.size()));
        mesh_.nodes.push_back(x);
        mesh_.node_ids.push_back(id);
        return;
      }
      case Section::kElement: {
        if (pending_.empty()) {
          pending_source_ = *source_;
          pending_line_ = line_;
        }
        for (auto f : fields) {
          const long long v = int_field(f, "in *ELEMENT data");
          // Entries after the id are node ids, resolved at once so that an
          // undefined node is reported on its own line.
          pending_.push_back(pending_.empty() ? v : node_ref(v));
          if (pending_.size() > 21)
            fail(fmt::format("element {} has more than 20 nodes; a C3D20 lists exactly 20",
                             pending_.front()));
        }
        if (pending_.size() == 21) {
          Hex20Nodes conn{};
          for (std::size_t a = 0; a < 20; ++a) conn[a] = static_cast<std::int32_t>(pending_[a + 1]);
          if (!element_index_.emplace(pending_[0], static_cast<std::int32_t>(mesh_.elements.size()))
                   .second)
            fail(fmt::format("element {} is defined twice; give each element a unique id",
                             pending_[0]));
          mesh_.elements.push_back(conn);
          mesh_.element_ids.push_back(pending_[0]);
          mesh_.element_block.push_back(current_block_);
          pending_.clear();
        }
        return;
      }
      case Section::kNset:
      case Section::kElset: {
        const bool nodes = section_ == Section::kNset;
        auto& set = nodes ? mesh_.node_sets[current_set_] : mesh_.element_sets[current_set_];
        if (generate_) {
          if (fields.size() < 2 || fields.size() > 3)
            fail("GENERATE data needs 'first, last[, step]'");
          const long long a = int_field(fields[0], "(first)"), b = int_field(fields[1], "(last)");
          const long long s = fields.size() == 3 ? int_field(fields[2], "(step)") : 1;
          if (s <= 0 || b < a) fail("GENERATE needs first <= last and a positive step");
          for (long long id = a; id <= b; id += s)
            set.push_back(nodes ? node_ref(id) : element_ref(id));
          return;
        }
        for (auto f : fields) {
          if (f.empty()) continue;
          if (const auto id = to_int(f)) {
            set.push_back(nodes ? node_ref(*id) : element_ref(*id));
            continue;
          }
          append_named_set(set, f, nodes);
        }
        return;
      }
      case Section::kSurface: {
        if (fields.size() != 2) fail("*SURFACE data needs 'element or element set, S1..S6'");
        const std::string label = upper(fields[1]);
        if (label.size() != 2 || label[0] != 'S' || label[1] < '1' || label[1] > '6')
          fail(fmt::format("face label '{}' is not one of S1..S6", fields[1]));
        const auto face = static_cast<std::int8_t>(label[1] - '1');
        auto& faces = mesh_.face_sets[current_set_];
        if (const auto id = to_int(fields[0])) {
          faces.push_back({element_ref(*id), face});
        } else {
          std::vector<std::int32_t> elems;
          append_named_set(elems, fields[0], false);
          for (auto e : elems) faces.push_back({e, face});
        }
        return;
      }
    }
  }

  void append_named_set(std::vector<std::int32_t>& set, std::string_view name, bool nodes) {
    const std::string key = upper(name);
    if (nodes) {
      const auto it = node_set_keys_.find(key);
      if (it == node_set_keys_.end())
        fail(fmt::format("'{}' is neither a node id nor a defined node set", name));
      const auto& src = mesh_.node_sets.at(it->second);
      set.insert(set.end(), src.begin(), src.end());
      return;
    }
    if (const auto it = element_set_keys_.find(key); it != element_set_keys_.end()) {
      const auto src = mesh_.element_sets.at(it->second);
      set.insert(set.end(), src.begin(), src.end());
      return;
    }
    if (const auto it = block_keys_.find(key); it != block_keys_.end()) {
      for (std::size_t e = 0; e < mesh_.elements.size(); ++e)
        if (mesh_.element_block[e] == it->second) set.push_back(static_cast<std::int32_t>(e));
      return;
    }
    fail(fmt::format("'{}' is neither an element id nor a defined element set", name));
  }

  DeckKeywords* handler_ = nullptr;
  Mesh mesh_;
  Section section_ = Section::kSkip;
  std::map<std::string, std::string> params_;
  const std::string* source_ = nullptr;
  int line_ = 0;
  std::unordered_map<long long, std::int32_t> node_index_, element_index_;
  std::map<std::string, std::int32_t> block_keys_;
  std::map<std::string, std::string> node_set_keys_, element_set_keys_, surface_keys_;
  std::string nset_for_nodes_, current_set_;
  std::int32_t current_block_ = 0;
  bool generate_ = false;
  std::vector<long long> pending_;
  std::string pending_source_;
  int pending_line_ = 0;
  std::vector<std::pair<std::string, std::string>> element_types_;
  std::string keyword_text_;
};

}  // namespace trackbed::continuum::abaqus_detail
