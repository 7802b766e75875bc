#include "trackbed/app/schema.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace trackbed::app {

namespace {

std::string join_issues(const std::vector<SchemaIssue>& issues) {
  std::string out;
  for (const auto& i : issues) {
    if (!out.empty()) out += '\n';
    out += i.format();
  }
  return out;
}

std::string type_name(KeyType t) {
  switch (t) {
    case KeyType::kFloat:
      return "number";
    case KeyType::kInteger:
      return "integer";
    case KeyType::kBoolean:
      return "boolean";
    case KeyType::kString:
      return "string";
    case KeyType::kFloatArray:
      return "array of numbers";
    case KeyType::kFloatTable2D:
      return "array of number arrays";
    case KeyType::kStringArray:
      return "array of strings";
    case KeyType::kTable:
      return "table";
    case KeyType::kTableArray:
      return "array of tables";
  }
  return "?";
}

std::string node_type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table:
      return "table";
    case toml::node_type::array:
      return "array";
    case toml::node_type::string:
      return "string";
    case toml::node_type::integer:
      return "integer";
    case toml::node_type::floating_point:
      return "float";
    case toml::node_type::boolean:
      return "boolean";
    case toml::node_type::date:
      return "date";
    case toml::node_type::time:
      return "time";
    case toml::node_type::date_time:
      return "date-time";
    default:
      return "nothing";
  }
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string fmt_num(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:g}", v);
}

bool is_number(const toml::node& n) { return n.is_integer() || n.is_floating_point(); }

double number_of(const toml::node& n) {
  if (n.is_integer()) return static_cast<double>(n.as_integer()->get());
  return n.as_floating_point()->get();
}

std::string join_path(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

/// Range check of one number; returns an empty string when inside.
std::string range_problem(const KeySpec& spec, double v) {
  if (!std::isfinite(v))
    return fmt::format("value {} is not finite; allowed: {}", v, allowed_text(spec));
  const bool low = spec.min_exclusive ? !(v > spec.min) : !(v >= spec.min);
  const bool high = !(v <= spec.max);
  if (low || high) {
    return fmt::format("value {} is out of range; allowed: {}{}", fmt_num(v), allowed_text(spec),
                       spec.unit.empty() ? "" : " [" + spec.unit + "]");
  }
  return {};
}

void insert_default(toml::table& table, const KeySpec& key) {
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::monostate>) {
          // optional without default: stays absent
        } else if constexpr (std::is_same_v<T, std::vector<double>>) {
          toml::array a;
          for (double x : v) a.push_back(x);
          table.insert_or_assign(key.name, std::move(a));
        } else if constexpr (std::is_same_v<T, std::vector<std::vector<double>>>) {
          toml::array a;
          for (const auto& row : v) {
            toml::array r;
            for (double x : row) r.push_back(x);
            a.push_back(std::move(r));
          }
          table.insert_or_assign(key.name, std::move(a));
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          toml::array a;
          for (const auto& x : v) a.push_back(x);
          table.insert_or_assign(key.name, std::move(a));
        } else {
          table.insert_or_assign(key.name, v);
        }
      },
      key.fallback);
}

void check_value(toml::node& node, const KeySpec& spec, const std::string& dotted,
                 const std::string& file, std::vector<SchemaIssue>& issues) {
  auto wrong_type = [&] {
    issues.push_back(issue_at(&node, file, dotted,
                              fmt::format("wrong type: got {}, expected {}", node_type_name(node),
                                          type_name(spec.type))));
  };
  auto check_string_choice = [&](const toml::node& n, const std::string& s) {
    if (!spec.choices.empty() &&
        std::find(spec.choices.begin(), spec.choices.end(), s) == spec.choices.end()) {
      issues.push_back(
          issue_at(&n, file, dotted,
                   fmt::format("'{}' is not allowed; allowed: {}", s, allowed_text(spec))));
    }
  };
  switch (spec.type) {
    case KeyType::kFloat:
    case KeyType::kInteger: {
      if (spec.type == KeyType::kInteger ? !node.is_integer() : !is_number(node)) {
        wrong_type();
        return;
      }
      const std::string p = range_problem(spec, number_of(node));
      if (!p.empty()) issues.push_back(issue_at(&node, file, dotted, p));
      return;
    }
    case KeyType::kBoolean:
      if (!node.is_boolean()) wrong_type();
      return;
    case KeyType::kString:
      if (!node.is_string()) {
        wrong_type();
        return;
      }
      check_string_choice(node, node.as_string()->get());
      return;
    case KeyType::kFloatArray:
    case KeyType::kFloatTable2D:
    case KeyType::kStringArray: {
      auto* arr = node.as_array();
      if (arr == nullptr) {
        wrong_type();
        return;
      }
      if (spec.type == KeyType::kFloatArray && spec.length != 0 && arr->size() != spec.length) {
        issues.push_back(issue_at(
            &node, file, dotted,
            fmt::format("array has {} entries; expected exactly {}", arr->size(), spec.length)));
      }
      for (std::size_t i = 0; i < arr->size(); ++i) {
        toml::node& el = *arr->get(i);
        const std::string ed = fmt::format("{}[{}]", dotted, i);
        if (spec.type == KeyType::kStringArray) {
          if (!el.is_string()) {
            issues.push_back(
                issue_at(&el, file, ed,
                         fmt::format("wrong type: got {}, expected string", node_type_name(el))));
          } else {
            check_string_choice(el, el.as_string()->get());
          }
        } else if (spec.type == KeyType::kFloatArray) {
          if (!is_number(el)) {
            issues.push_back(
                issue_at(&el, file, ed,
                         fmt::format("wrong type: got {}, expected number", node_type_name(el))));
          } else if (auto p = range_problem(spec, number_of(el)); !p.empty()) {
            issues.push_back(issue_at(&el, file, ed, p));
          }
        } else {
          auto* row = el.as_array();
          if (row == nullptr) {
            issues.push_back(issue_at(
                &el, file, ed,
                fmt::format("wrong type: got {}, expected array of numbers", node_type_name(el))));
            continue;
          }
          if (spec.length != 0 && row->size() != spec.length) {
            issues.push_back(issue_at(
                &el, file, ed,
                fmt::format("row has {} entries; expected exactly {}", row->size(), spec.length)));
          }
          for (std::size_t j = 0; j < row->size(); ++j) {
            const toml::node& x = *row->get(j);
            if (!is_number(x)) {
              issues.push_back(
                  issue_at(&x, file, fmt::format("{}[{}]", ed, j),
                           fmt::format("wrong type: got {}, expected number", node_type_name(x))));
            } else if (!std::isfinite(number_of(x))) {
              issues.push_back(
                  issue_at(&x, file, fmt::format("{}[{}]", ed, j), "value is not finite"));
            }
          }
        }
      }
      return;
    }
    case KeyType::kTable:
      if (!node.is_table()) {
        wrong_type();
        return;
      }
      validate_table(*node.as_table(), *spec.table, dotted, file, issues);
      return;
    case KeyType::kTableArray: {
      if (!node.is_array_of_tables()) {
        wrong_type();
        return;
      }
      auto* arr = node.as_array();
      for (std::size_t i = 0; i < arr->size(); ++i) {
        validate_table(*arr->get(i)->as_table(), *spec.table, fmt::format("{}[{}]", dotted, i),
                       file, issues);
      }
      return;
    }
  }
}

}  // namespace

std::string SchemaIssue::format() const {
  return fmt::format("{}:{}:{}: key '{}': {}", file, line, column, key, message);
}

ScenarioError::ScenarioError(std::vector<SchemaIssue> issues)
    : std::runtime_error(join_issues(issues)), issues_(std::move(issues)) {}

SchemaIssue issue_at(const toml::node* node, const std::string& file, const std::string& key,
                     const std::string& message) {
  SchemaIssue i;
  i.file = file;
  i.key = key;
  i.message = message;
  if (node != nullptr) {
    i.line = node->source().begin.line;
    i.column = node->source().begin.column;
  }
  if (i.line == 0) {
    i.line = 1;
    i.column = 1;
  }
  return i;
}

SchemaIssue missing_key_issue(const toml::node* table, const std::string& file,
                              const std::string& dotted, const KeySpec& key) {
  return issue_at(
      table, file, dotted,
      fmt::format("missing required key ({}, {}{}): {}", type_name(key.type), allowed_text(key),
                  key.unit.empty() ? "" : " [" + key.unit + "]", key.doc));
}

std::string allowed_text(const KeySpec& key) {
  if (!key.choices.empty()) {
    std::string s = "one of: ";
    for (std::size_t i = 0; i < key.choices.size(); ++i) {
      s += (i ? ", " : "") + key.choices[i];
    }
    return s;
  }
  const bool has_min = std::isfinite(key.min);
  const bool has_max = std::isfinite(key.max);
  std::string s;
  if (has_min && has_max) {
    s = fmt::format("{} {} x <= {}", fmt_num(key.min),
                    key.min_exclusive ? "<" : "<=", fmt_num(key.max));
  } else if (has_min) {
    s = fmt::format("x {} {}", key.min_exclusive ? ">" : ">=", fmt_num(key.min));
  } else if (has_max) {
    s = fmt::format("x <= {}", fmt_num(key.max));
  } else {
    s = "any " + type_name(key.type);
  }
  return s;
}

void validate_table(toml::table& table, const TableSpec& spec, const std::string& path,
                    const std::string& file, std::vector<SchemaIssue>& issues) {
  if (spec.map_of) {
    for (auto&& [k, v] : table) {
      const std::string dotted = join_path(path, std::string(k.str()));
      if (!v.is_table()) {
        issues.push_back(
            issue_at(&v, file, dotted,
                     fmt::format("wrong type: got {}, expected table", node_type_name(v))));
        continue;
      }
      validate_table(*v.as_table(), *spec.map_of, dotted, file, issues);
    }
    return;
  }
  // Unknown keys first (a typo is the likeliest reason for a "missing" key).
  for (auto&& [k, v] : table) {
    const std::string name(k.str());
    const auto it = std::find_if(spec.keys.begin(), spec.keys.end(),
                                 [&](const KeySpec& s) { return s.name == name; });
    if (it != spec.keys.end()) continue;
    std::string allowed;
    std::string best;
    std::size_t best_d = 3;
    for (const auto& s : spec.keys) {
      allowed += (allowed.empty() ? "" : ", ") + s.name;
      const std::size_t d = edit_distance(name, s.name);
      if (d < best_d) {
        best_d = d;
        best = s.name;
      }
    }
    SchemaIssue i = issue_at(&v, file, join_path(path, name),
                             fmt::format("unknown key{}; allowed keys in [{}]: {}",
                                         best.empty() ? "" : " (did you mean '" + best + "'?)",
                                         path.empty() ? "top level" : path, allowed));
    const auto& ks = k.source();
    if (ks.begin.line != 0) {
      i.line = ks.begin.line;
      i.column = ks.begin.column;
    }
    issues.push_back(std::move(i));
  }
  for (const auto& key : spec.keys) {
    const std::string dotted = join_path(path, key.name);
    toml::node* node = table.get(key.name);
    if (node == nullptr) {
      if (key.required) {
        issues.push_back(missing_key_issue(&table, file, dotted, key));
        continue;
      }
      if (key.type == KeyType::kTable && std::holds_alternative<std::monostate>(key.fallback) &&
          key.table) {
        // An absent sub-table whose keys all have defaults is filled in too,
        // so that readers see every documented default.
        bool all_optional = key.table->map_of == nullptr;
        for (const auto& sub : key.table->keys) all_optional = all_optional && !sub.required;
        if (all_optional && !key.table->keys.empty()) {
          table.insert_or_assign(key.name, toml::table{});
          validate_table(*table.get(key.name)->as_table(), *key.table, dotted, file, issues);
        }
        continue;
      }
      insert_default(table, key);
      continue;
    }
    check_value(*node, key, dotted, file, issues);
  }
}

namespace {

std::string default_text(const KeySpec& k) {
  return std::visit(
      [&](const auto& v) -> std::string {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::monostate>) {
          return k.required ? "**required**" : "(none)";
        } else if constexpr (std::is_same_v<T, double>) {
          return fmt_num(v);
        } else if constexpr (std::is_same_v<T, std::int64_t>) {
          return std::to_string(v);
        } else if constexpr (std::is_same_v<T, bool>) {
          return v ? "true" : "false";
        } else if constexpr (std::is_same_v<T, std::string>) {
          return "\"" + v + "\"";
        } else if constexpr (std::is_same_v<T, std::vector<double>>) {
          std::string s = "[";
          for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + fmt_num(v[i]);
          return s + "]";
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          std::string s = "[";
          for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
          return s + "]";
        } else {
          return fmt::format("{} rows", v.size());
        }
      },
      k.fallback);
}

void markdown_table(const TableSpec& spec, const std::string& path, std::string& out) {
  out += fmt::format("\n### `[{}]`\n\n", path.empty() ? "top level" : path);
  if (!spec.doc.empty()) out += spec.doc + "\n\n";
  if (spec.map_of) {
    out += fmt::format("Any number of user-named entries `[{}.<name>]`, each laid out as below.\n",
                       path);
    markdown_table(*spec.map_of, path + ".<name>", out);
    return;
  }
  out += "| key | type | unit | allowed | default | meaning |\n|---|---|---|---|---|---|\n";
  for (const auto& k : spec.keys) {
    std::string allowed =
        (k.type == KeyType::kTable || k.type == KeyType::kTableArray || k.type == KeyType::kBoolean)
            ? ""
            : allowed_text(k);
    if (k.length != 0) allowed += fmt::format("{}length {}", allowed.empty() ? "" : "; ", k.length);
    out += fmt::format("| `{}` | {} | {} | {} | {} | {} |\n", k.name, type_name(k.type),
                       k.unit.empty() ? "" : k.unit, allowed, default_text(k), k.doc);
  }
  for (const auto& k : spec.keys) {
    if ((k.type == KeyType::kTable || k.type == KeyType::kTableArray) && k.table) {
      markdown_table(*k.table,
                     join_path(path, k.name) + (k.type == KeyType::kTableArray ? "[]" : ""), out);
    }
  }
}

}  // namespace

std::string schema_markdown(const TableSpec& spec, const std::string& title) {
  std::string out = "# " + title + "\n";
  markdown_table(spec, "", out);
  return out;
}

}  // namespace trackbed::app
