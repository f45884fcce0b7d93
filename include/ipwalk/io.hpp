// Reading and writing: YAML parameter files, controller tables (CSV, JSON,
// MATLAB .mat), C99 headers for embedded controllers, and the JSON forms of
// ipwalk's reports. Every reader validates and throws InputError naming the
// file, key and value.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

/// Size bounds of every input (config keys and command-line options), so that
/// a typo fails with a message instead of bad_alloc.
inline constexpr int kMaxCells = 100000;         ///< verify.cells, --cells
inline constexpr int kMaxTablePoints = 100000;   ///< table_points, --points
inline constexpr int kMaxTableNodes = 100000;    ///< engine.max_nodes, --max-nodes
inline constexpr std::size_t kMaxTargets = 1000;  ///< targets of a config
inline constexpr std::size_t kMaxTableRows = 1000000;  ///< rows of a table read from a file

/// Parses and validates a parameter file given as text; `source` names it in errors.
Config parse_config(const std::string& yaml_text, const std::string& source);
/// Reads, parses and validates a parameter file.
Config load_config(const std::string& path);
/// Throws InputError, with the rule, if a value is out of its domain: walker
/// and limit values outside [1e-6, 1e6] (SI), step_angle_max + its error at or
/// above 45 deg, an error wider than the range it perturbs, a target outside
/// [0, speed_max], a size above its bound, an unsafe name, ...
void validate(const Config& config, const std::string& source);

/// CSV with header `omega,p,phi` (SI units), one node per line.
ControllerTable table_from_csv(const std::string& text, const std::string& source);
std::string table_to_csv(const ControllerTable& table);

/// JSON object with arrays `omega`, `p`, `phi` (or such an object under `table`).
/// Unknown keys are rejected (beside a top-level table, the keys a design
/// export carries are allowed: name, target, config, certificate, design, note).
ControllerTable table_from_json(const nlohmann::json& j, const std::string& source);
/// A JSON value for an error message, bounded: arrays and objects by their
/// type only (never dumped: they may be nested without limit), others cut at 40 characters.
std::string json_value_text(const nlohmann::json& value);
/// The array `value` (found under `key`) as numbers, at most the table-row bound;
/// InputError naming `source`, the key and the entry otherwise.
std::vector<double> json_numbers(const nlohmann::json& value, const std::string& key, const std::string& source);
/// Parses JSON text, rejecting duplicate keys and numbers out of range.
nlohmann::json parse_json(const std::string& text, const std::string& source);
/// parse_json, then table_from_json.
ControllerTable table_from_json_text(const std::string& text, const std::string& source);
nlohmann::json table_to_json(const ControllerTable& table);

/// A table stored in a MATLAB file, in the layout of the paper's code: a
/// struct `C` with fields `wMeasured` (n), `wTarget` (k), `p` and `phi` (n x k).
struct MatTables {
  std::vector<double> speeds;           ///< wMeasured
  std::vector<double> targets;          ///< wTarget
  std::vector<std::vector<double>> push_off;    ///< [target][node]
  std::vector<std::vector<double>> step_angle;  ///< [target][node]
  /// Written as C.config when not null (the authors' C carries the
  /// parameters): an object becomes a struct, a number a double, an array of
  /// numbers a row vector, a string a char array. Read back the other way
  /// (a 1 x 1 double as a number, NaN as null; anything else left out), so a
  /// value reads back as mat_round_trip(value); null if C has no config.
  nlohmann::json config;
  /// Written as C.stability when not null, the same way (one entry per
  /// target: the goal-set bounds, worst-case steps, how they were found).
  nlohmann::json stability;
};
MatTables read_mat(const std::string& path);
/// What a JSON value reads back as from MatTables::config after write_mat:
/// objects, numbers and strings as they are, an array of numbers (null: NaN)
/// as itself or, of one element, as that element; anything else (booleans,
/// nulls outside arrays, arrays of other things, objects left with nothing)
/// left out (null).
nlohmann::json mat_round_trip(const nlohmann::json& value);
void write_mat(const std::string& path, const MatTables& tables);
/// Column `target_index` of a MatTables as a controller table.
ControllerTable mat_column(const MatTables& tables, std::size_t target_index, const std::string& source);
/// Index of the target nearest to `target` (the first one if none is given).
std::size_t nearest_target(const std::vector<double>& targets, std::optional<double> target);
/// The column of a .mat for `target` (nearest_target); without a target, a
/// file of several columns is refused (InputError naming `source` and
/// listing their targets).
std::size_t mat_target_index(const MatTables& tables, std::optional<double> target, const std::string& source);
/// The table of a .mat for `target`: mat_column at mat_target_index.
ControllerTable mat_table(const MatTables& tables, std::optional<double> target, const std::string& source);

/// Reads a table by file extension: .csv, .json or .mat (for .mat, the column
/// whose wTarget is nearest to `target`; without a target, a file of several
/// columns is refused with the list of its targets).
ControllerTable read_table(const std::string& path, std::optional<double> target = std::nullopt);

/// A finite number spelt by the whole of `text` (std::stod's syntax); nullopt otherwise.
std::optional<double> parse_finite(const std::string& text);

/// `LO:HI:N` of a command line (targets, scales): three finite numbers. Each
/// caller checks its own ranges and that N is whole.
struct LinearRange {
  double lo = 0.0, hi = 0.0, count = 0.0;
  /// `count` values from lo to hi, the last exactly hi (lo alone if count is 1).
  std::vector<double> values() const;
};
/// nullopt if `text` is not three finite numbers separated by ':'.
std::optional<LinearRange> parse_linear_range(const std::string& text);

/// Writes text to a file, throwing InputError naming the path on failure.
void write_text(const std::string& path, const std::string& text);

/// A dependency-free C99 header holding the table and an interpolation
/// function `<symbol>_control(T measured, T* push_off, T* step_angle)` that
/// reproduces ControllerTable::at, in the table's arithmetic (T double, or
/// float for a binary32 table), with the rounding bound it is certified for.
/// `defines` become `#define <SYMBOL>_<name> <value>` (the target, goal set, D, ...).
std::string table_to_c_header(const ControllerTable& table, const std::string& symbol,
                              const std::string& comment,
                              const std::vector<std::pair<std::string, std::string>>& defines = {});

/// A C initializer `{ v0, v1, ... }` that reads back bit for bit: doubles
/// (17 significant digits), or with binary32 floats (9 digits and an `f`
/// suffix; the values must be floats already), four per line after `indent`.
std::string c_initializer(const std::vector<double>& values, const std::string& indent,
                          Arithmetic arithmetic = Arithmetic::binary64);
/// C99 source of `static inline void <function>(<params>T measured, T*
/// push_off, T* step_angle)`, T double (binary64) or float (binary32): the
/// lookup of ControllerTable::at over C arrays (or expressions indexable by
/// [k]) of `nodes` entries, every operation in T.
std::string c_control_function(const std::string& function, const std::string& params, const std::string& speeds,
                               const std::string& push_off, const std::string& step_angle, const std::string& nodes,
                               Arithmetic arithmetic = Arithmetic::binary64);

/// The config as values, with the parameter file's key names.
nlohmann::json to_json(const Config& config);
nlohmann::json to_json(const Disturbance& disturbance);
/// What every JSON export starts with: its format name and version, the
/// ipwalk version, and the units of every quantity.
nlohmann::json export_header(const std::string& format);

}  // namespace ipwalk
