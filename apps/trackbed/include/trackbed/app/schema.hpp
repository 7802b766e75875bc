#pragma once
/// \file
/// A small declarative schema for TOML scenario files: each table lists its
/// keys with type, unit, range, choices and default. Validation refuses
/// unknown keys, wrong types, missing required keys and out-of-range values
/// with `file:line:column`, the dotted key and what is allowed, and fills in
/// the documented defaults, so that the code reading a validated table never
/// meets a missing or mistyped value. The same schema renders
/// scenarios/README.md (schema_markdown), so the documentation cannot drift
/// from what the program accepts.

#include <toml++/toml.h>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace trackbed::app {

/// The type a scenario key must have.
enum class KeyType {
  kFloat,         ///< TOML float (an integer literal is accepted and stored as float)
  kInteger,       ///< TOML integer
  kBoolean,       ///< TOML boolean
  kString,        ///< TOML string (optionally one of `choices`)
  kFloatArray,    ///< array of numbers (length `length` if non-zero)
  kFloatTable2D,  ///< array of arrays of numbers, each of length `length` (rows, e.g. points)
  kStringArray,   ///< array of strings (each one of `choices` if given)
  kTable,         ///< sub-table described by `table`
  kTableArray,    ///< array of tables ([[key]]) each described by `table`
};

struct TableSpec;

/// Default value of an optional key (monostate: optional without default).
using KeyDefault =
    std::variant<std::monostate, double, std::int64_t, bool, std::string, std::vector<double>,
                 std::vector<std::vector<double>>, std::vector<std::string>>;

/// One key of a table.
struct KeySpec {
  std::string name;                ///< key name (bare TOML key)
  KeyType type = KeyType::kFloat;  ///< required type
  bool required = false;           ///< refuse the file if absent
  KeyDefault fallback;             ///< value filled in when absent and not required
  std::string unit;                ///< SI unit for the documentation ("m", "Pa", "-")
  std::string doc;                 ///< one-line meaning of the key
  double min = -std::numeric_limits<double>::infinity();  ///< smallest allowed number
  double max = std::numeric_limits<double>::infinity();   ///< largest allowed number
  bool min_exclusive = false;              ///< if true the value must be > min, else >= min
  std::vector<std::string> choices;        ///< allowed strings (empty: any)
  std::size_t length = 0;                  ///< required array (row) length; 0: any
  std::shared_ptr<const TableSpec> table;  ///< layout of a kTable/kTableArray value
};

/// A table: its keys, or (when `map_of` is set) any number of user-named
/// entries that all follow `map_of` (e.g. [materials.<name>]).
struct TableSpec {
  std::string doc;            ///< what the table describes
  std::vector<KeySpec> keys;  ///< the allowed keys
  std::shared_ptr<const TableSpec>
      map_of;  ///< if set: every key is a user-named sub-table of this layout
};

/// One refused item: where, which key, and the message.
struct SchemaIssue {
  std::string file;          ///< scenario file path
  std::uint32_t line = 0;    ///< 1-based line (0 if unknown)
  std::uint32_t column = 0;  ///< 1-based column (0 if unknown)
  std::string key;           ///< dotted key path, e.g. "load.train.speed_kmh"
  std::string message;       ///< what is wrong and what is allowed
  /// "file:line:column: key 'k': message".
  [[nodiscard]] std::string format() const;
};

/// Thrown when a scenario is refused; what() lists every issue, one per line.
class ScenarioError : public std::runtime_error {
 public:
  /// Builds the exception from one or more issues.
  explicit ScenarioError(std::vector<SchemaIssue> issues);
  /// The individual issues, in file order of discovery.
  [[nodiscard]] const std::vector<SchemaIssue>& issues() const { return issues_; }

 private:
  std::vector<SchemaIssue> issues_;
};

/// Validates `table` (at dotted path `path`, "" for the root) against `spec`,
/// appending every problem to `issues` and inserting the defaults of absent
/// optional keys. Integer literals given for float keys are converted in place.
void validate_table(toml::table& table, const TableSpec& spec, const std::string& path,
                    const std::string& file, std::vector<SchemaIssue>& issues);

/// Makes an issue located at `node` (or at the file start when null).
[[nodiscard]] SchemaIssue issue_at(const toml::node* node, const std::string& file,
                                   const std::string& key, const std::string& message);

/// The issue of a required key `key` missing at dotted path `dotted` from the table
/// `table` (located there): its type, what is allowed, its unit and its doc. Also
/// for keys that only a rule between keys makes required (E unless rigid).
[[nodiscard]] SchemaIssue missing_key_issue(const toml::node* table, const std::string& file,
                                            const std::string& dotted, const KeySpec& key);

/// Renders `spec` as Markdown tables (one section per table), for scenarios/README.md.
[[nodiscard]] std::string schema_markdown(const TableSpec& spec, const std::string& title);

/// Human-readable allowed-values text of a key ("0.0 < x <= 1.0", "one of: a, b").
[[nodiscard]] std::string allowed_text(const KeySpec& key);

}  // namespace trackbed::app
