// The MATLAB .mat tables of io.hpp: the authors' struct C, read (after the
// structural check of detail/mat_elements.hpp) and written with matio,
// loaded at the first use.
#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include <matio.h>
#include <nlohmann/json.hpp>

#include "ipwalk/detail/io_text.hpp"
#include "ipwalk/detail/mat_elements.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {

using detail::format_double;
using detail::read_text;

namespace {

/// matio, loaded when a .mat file is first read or written instead of with
/// the program: it brings HDF5 and through it libcurl and a TLS stack, about
/// 35 libraries and 20 ms of start-up for every command (the design of three
/// controllers takes a quarter of a second). The library is the one the build
/// was configured with, by its soname (CMakeLists.txt); the functions are its
/// own, found by name.
// matio's functions used here: (its name, ours).
#define IPWALK_MATIO_FUNCTIONS(X)                                                                       \
  X(Mat_Open, open) X(Mat_Close, close) X(Mat_VarFree, var_free) X(Mat_VarGetNumberOfFields, number_of_fields) \
  X(Mat_VarGetStructFieldnames, field_names) X(Mat_VarGetStructFieldByName, field_by_name)               \
  X(Mat_VarRead, var_read) X(Mat_VarCreate, var_create) X(Mat_VarCreateStruct, var_create_struct)         \
  X(Mat_VarSetStructFieldByName, set_field_by_name) X(Mat_CreateVer, create_ver) X(Mat_VarWrite, var_write)

struct Matio {
#define IPWALK_MATIO_POINTER(matio_name, name) decltype(&::matio_name) name;
  IPWALK_MATIO_FUNCTIONS(IPWALK_MATIO_POINTER)
#undef IPWALK_MATIO_POINTER
};

const Matio& matio() {
  static const Matio loaded = [] {
    void* library = dlopen(IPWALK_MATIO_SONAME, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
      const char* why = dlerror();
      throw std::runtime_error(std::string("cannot load matio (" IPWALK_MATIO_SONAME ") for .mat files: ") +
                               (why ? why : "unknown error"));
    }
    Matio m{};
    const auto find = [&](auto& function, const char* name) {
      function = reinterpret_cast<std::remove_reference_t<decltype(function)>>(dlsym(library, name));
      if (!function) throw std::runtime_error(std::string(IPWALK_MATIO_SONAME " has no function ") + name);
    };
#define IPWALK_MATIO_FIND(matio_name, name) find(m.name, #matio_name);
    IPWALK_MATIO_FUNCTIONS(IPWALK_MATIO_FIND)
#undef IPWALK_MATIO_FIND
    return m;
  }();
  return loaded;
}

struct MatFile {
  mat_t* handle = nullptr;
  ~MatFile() {
    if (handle) matio().close(handle);
  }
};
/// A matio variable that is freed unless handed on (release()).
struct VarFree {
  void operator()(matvar_t* v) const { matio().var_free(v); }
};
using OwnedVar = std::unique_ptr<matvar_t, VarFree>;

/// The struct's field table is what Mat_VarGetStructFieldByName walks: check
/// it before asking (a file cut inside the field names leaves it half-built).
/// A 1 x 1 struct of 1 to 64 fields, every name and field slot there.
bool well_formed_struct(const matvar_t* c) {
  const std::size_t fields = matio().number_of_fields(const_cast<matvar_t*>(c));
  char* const* names = matio().field_names(c);
  bool ok = c->rank == 2 && c->dims && c->dims[0] == 1 && c->dims[1] == 1 && fields >= 1 && fields <= 64 && names &&
            c->data && c->data_size == sizeof(matvar_t*) && c->nbytes >= fields * sizeof(matvar_t*);
  for (std::size_t i = 0; ok && i < fields; ++i) ok = names[i] != nullptr;
  return ok;
}

void check_struct(const matvar_t* c, const std::string& source) {
  if (!well_formed_struct(c)) {
    throw InputError(source + ": variable 'C' is not a well-formed 1 x 1 struct (damaged or truncated file)");
  }
}

/// A rank-2 array's value count, unless rows x cols overflows.
std::optional<std::size_t> value_count(const matvar_t* v) {
  if (v->rank != 2 || !v->dims) return std::nullopt;
  const std::size_t rows = v->dims[0], cols = v->dims[1], count = rows * cols;
  if (cols != 0 && count / cols != rows) return std::nullopt;
  return count;
}

/// The data holds `count` values of `bytes` each (a short read leaves it
/// shorter than its dimensions say).
bool holds(const matvar_t* v, std::size_t count, std::size_t bytes) {
  return v->data_size >= 0 && static_cast<std::size_t>(v->data_size) == bytes && v->nbytes >= count * bytes;
}

std::vector<double> mat_field(matvar_t* c, const char* name, const std::string& source, std::size_t* rows,
                              std::size_t* cols) {
  matvar_t* field = matio().field_by_name(c, name, 0);
  if (!field) throw InputError(source + ": struct 'C' has no field '" + name + "'");
  if (field->class_type != MAT_C_DOUBLE || field->isComplex || field->rank != 2 || !field->dims || !field->data) {
    throw InputError(source + ": field 'C." + name + "' must be a real double matrix");
  }
  *rows = field->dims[0];
  *cols = field->dims[1];
  const std::optional<std::size_t> count = value_count(field);
  if (!count || !holds(field, *count, sizeof(double))) {
    throw InputError(source + ": field 'C." + name + "' holds fewer values than its " + std::to_string(*rows) + " x " +
                     std::to_string(*cols) + " dimensions (damaged or truncated file)");
  }
  const auto* data = static_cast<const double*>(field->data);
  return std::vector<double>(data, data + *count);
}

/// Deepest C.config nesting read back (the configs ipwalk writes have 2).
constexpr int kMaxConfigDepth = 8;

/// A MATLAB value as JSON, the inverse of mat_of_json (below) where it can be:
/// a 1 x 1 struct -> object, a real double 1 x 1 -> number, any other real
/// double vector -> array (NaN -> null), a char row (bytes, or UTF-16 that is
/// all ASCII) -> string; null
/// for anything else, for a value whose data is shorter than its
/// dimensions, and below kMaxConfigDepth. Only a warning uses it.
nlohmann::json json_of_mat(matvar_t* v, int depth) {
  if (!v || depth > kMaxConfigDepth) return nullptr;
  const std::optional<std::size_t> values = value_count(v);
  if (!values) return nullptr;
  const std::size_t count = *values;
  if (v->class_type == MAT_C_STRUCT) {
    if (!well_formed_struct(v)) return nullptr;
    const std::size_t fields = matio().number_of_fields(v);
    char* const* names = matio().field_names(v);
    nlohmann::json out = nlohmann::json::object();
    for (std::size_t i = 0; i < fields; ++i) {
      nlohmann::json field = json_of_mat(matio().field_by_name(v, names[i], 0), depth + 1);
      if (!field.is_null()) out[names[i]] = std::move(field);
    }
    return out.empty() ? nlohmann::json() : out;  // as mat_round_trip: nothing readable is nothing
  }
  if (v->isComplex || std::min(v->dims[0], v->dims[1]) > 1) return nullptr;
  if (count == 0 && v->class_type == MAT_C_CHAR) return "";
  if (count == 0 && v->class_type == MAT_C_DOUBLE) return nlohmann::json::array();
  if (!v->data) return nullptr;
  if (v->class_type == MAT_C_CHAR) {
    if (holds(v, count, 1)) return std::string(static_cast<const char*>(v->data), count);
    // MATLAB saves text as UTF-16: ASCII is read back, anything else left out.
    if (!holds(v, count, 2)) return nullptr;
    std::string text(count, ' ');
    for (std::size_t i = 0; i < count; ++i) {
      std::uint16_t unit = 0;
      std::memcpy(&unit, static_cast<const char*>(v->data) + 2 * i, 2);
      if (unit >= 128) return nullptr;
      text[i] = static_cast<char>(unit);
    }
    return text;
  }
  if (v->class_type != MAT_C_DOUBLE || !holds(v, count, sizeof(double))) return nullptr;
  const auto* x = static_cast<const double*>(v->data);
  const auto number = [](double d) { return std::isnan(d) ? nlohmann::json() : nlohmann::json(d); };
  if (count == 1) return number(x[0]);
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < count; ++i) out.push_back(number(x[i]));
  return out;
}

}  // namespace

nlohmann::json mat_round_trip(const nlohmann::json& value) {
  if (value.is_number() || value.is_string()) return value;
  if (value.is_array()) {
    const bool numeric = std::all_of(value.begin(), value.end(), [](const nlohmann::json& x) {
      return x.is_number() || x.is_null();
    });
    if (!numeric) return nullptr;
    return value.size() == 1 ? value[0] : value;
  }
  if (!value.is_object()) return nullptr;
  nlohmann::json out = nlohmann::json::object();
  for (auto it = value.begin(); it != value.end(); ++it) {
    nlohmann::json field = mat_round_trip(it.value());
    if (!field.is_null()) out[it.key()] = std::move(field);
  }
  return out.empty() ? nlohmann::json() : out;
}

MatTables read_mat(const std::string& path) {
  detail::check_mat_elements(path, read_text(path));
  MatFile file{matio().open(path.c_str(), MAT_ACC_RDONLY)};
  if (!file.handle) throw InputError(path + ": cannot open as a MATLAB file");
  const OwnedVar c(matio().var_read(file.handle, "C"));
  if (!c) throw InputError(path + ": no variable 'C' (expected the struct C with wMeasured, wTarget, p, phi)");
  if (c->class_type != MAT_C_STRUCT) throw InputError(path + ": variable 'C' is not a struct");
  check_struct(c.get(), path);
  std::size_t r = 0, k = 0;
  MatTables out;
  out.speeds = mat_field(c.get(), "wMeasured", path, &r, &k);
  if (std::min(r, k) != 1) throw InputError(path + ": field 'C.wMeasured' must be a vector, got " + std::to_string(r) + " x " + std::to_string(k));
  out.targets = mat_field(c.get(), "wTarget", path, &r, &k);
  if (std::min(r, k) != 1) throw InputError(path + ": field 'C.wTarget' must be a vector, got " + std::to_string(r) + " x " + std::to_string(k));
  for (std::size_t j = 0; j < out.targets.size(); ++j) {
    if (!std::isfinite(out.targets[j])) {
      throw InputError(path + ": field 'C.wTarget(" + std::to_string(j + 1) + ")' = " + format_double(out.targets[j]) +
                       " is not finite");
    }
  }
  const std::size_t n = out.speeds.size(), targets = out.targets.size();
  if (n > kMaxTableRows || targets > kMaxTargets) {
    throw InputError(path + ": " + std::to_string(n) + " speeds x " + std::to_string(targets) + " targets, at most " +
                     std::to_string(kMaxTableRows) + " x " + std::to_string(kMaxTargets) + " are allowed");
  }
  for (const char* name : {"p", "phi"}) {
    const std::vector<double> m = mat_field(c.get(), name, path, &r, &k);
    if (r != n || k != targets) {
      throw InputError(path + ": field 'C." + name + "' must be " + std::to_string(n) + " x " + std::to_string(targets) +
                       " (wMeasured x wTarget), got " + std::to_string(r) + " x " + std::to_string(k));
    }
    auto& dest = std::string(name) == "p" ? out.push_off : out.step_angle;
    dest.assign(targets, std::vector<double>(n));
    for (std::size_t j = 0; j < targets; ++j)
      for (std::size_t i = 0; i < n; ++i) dest[j][i] = m[i + j * n];  // column-major
  }
  if (matvar_t* config = matio().field_by_name(c.get(), "config", 0)) out.config = json_of_mat(config, 0);
  return out;
}

namespace {

/// A variable matio built, owned; InputError naming `path` if it could not.
OwnedVar made(matvar_t* v, const std::string& path) {
  if (!v) throw InputError(path + ": cannot build a MATLAB value");
  return OwnedVar(v);
}

/// A JSON value as a MATLAB value: object -> struct, number -> double, array
/// of numbers (null: NaN) -> row vector, string -> char; null for anything
/// else (left out), and for an object with nothing left in it.
OwnedVar mat_of_json(const nlohmann::json& j, const std::string& path) {
  std::size_t dims[2] = {1, 1};
  if (j.is_number()) {
    double x = j.get<double>();
    return made(matio().var_create(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, &x, 0), path);
  }
  if (j.is_string()) {
    std::string text = j.get<std::string>();
    dims[1] = text.size();
    return made(matio().var_create(nullptr, MAT_C_CHAR, MAT_T_UINT8, 2, dims, text.data(), 0), path);
  }
  if (j.is_array()) {
    std::vector<double> row;
    for (const nlohmann::json& x : j) {
      if (!x.is_number() && !x.is_null()) return nullptr;
      row.push_back(x.is_number() ? x.get<double>() : std::numeric_limits<double>::quiet_NaN());
    }
    dims[1] = row.size();
    return made(matio().var_create(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, row.data(), 0), path);
  }
  if (!j.is_object()) return nullptr;
  // Only the fields that have a MATLAB value (none left empty).
  std::vector<std::pair<const char*, OwnedVar>> children;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (OwnedVar v = mat_of_json(it.value(), path)) children.emplace_back(it.key().c_str(), std::move(v));
  }
  if (children.empty()) return nullptr;  // a struct of no fields does not read back
  std::vector<const char*> fields;
  for (const auto& child : children) fields.push_back(child.first);
  OwnedVar s = made(matio().var_create_struct(nullptr, 2, dims, fields.data(), static_cast<unsigned>(fields.size())), path);
  for (auto& [name, v] : children) matio().set_field_by_name(s.get(), name, 0, v.release());
  return s;
}

}  // namespace

void write_mat(const std::string& path, const MatTables& t) {
  const std::size_t n = t.speeds.size(), k = t.targets.size();
  if (t.push_off.size() != k || t.step_angle.size() != k) throw InputError(path + ": p and phi need one column per target");
  std::vector<double> p(n * k), phi(n * k);
  for (std::size_t j = 0; j < k; ++j) {
    if (t.push_off[j].size() != n || t.step_angle[j].size() != n) throw InputError(path + ": every column needs one value per speed");
    for (std::size_t i = 0; i < n; ++i) {
      p[i + j * n] = t.push_off[j][i];
      phi[i + j * n] = t.step_angle[j][i];
    }
  }
  MatFile file{matio().create_ver(path.c_str(), nullptr, MAT_FT_MAT5)};
  if (!file.handle) throw InputError(path + ": cannot create MATLAB file");
  std::vector<const char*> fields = {"wMeasured", "wTarget", "p", "phi"};
  OwnedVar config = t.config.is_null() ? nullptr : mat_of_json(t.config, path);
  OwnedVar stability = t.stability.is_null() ? nullptr : mat_of_json(t.stability, path);
  if (config) fields.push_back("config");
  if (stability) fields.push_back("stability");
  std::size_t struct_dims[2] = {1, 1};
  const OwnedVar c =
      made(matio().var_create_struct("C", 2, struct_dims, fields.data(), static_cast<unsigned>(fields.size())), path);
  const auto add = [&](const char* name, std::vector<double> data, std::size_t rows, std::size_t cols) {
    std::size_t dims[2] = {rows, cols};
    // MAT_F_DONT_COPY_DATA would alias our buffer; let matio copy it.
    matvar_t* v = matio().var_create(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, data.data(), 0);
    matio().set_field_by_name(c.get(), name, 0, v);
  };
  add("wMeasured", t.speeds, n, 1);
  add("wTarget", t.targets, 1, k);
  add("p", p, n, k);
  add("phi", phi, n, k);
  if (config) matio().set_field_by_name(c.get(), "config", 0, config.release());
  if (stability) matio().set_field_by_name(c.get(), "stability", 0, stability.release());
  if (matio().var_write(file.handle, c.get(), MAT_COMPRESSION_NONE) != 0) throw InputError(path + ": writing struct C failed");
}

ControllerTable mat_column(const MatTables& t, std::size_t j, const std::string& source) {
  if (j >= t.targets.size()) throw InputError(source + ": no target column " + std::to_string(j));
  return ControllerTable(t.speeds, t.push_off[j], t.step_angle[j], source + " (C, target " + format_double(t.targets[j]) + ")");
}

std::size_t nearest_target(const std::vector<double>& targets, std::optional<double> target) {
  std::size_t best = 0;
  if (!target) return best;
  if (!std::isfinite(*target)) throw InputError("--target " + format_double(*target) + " is not finite");
  for (std::size_t j = 1; j < targets.size(); ++j) {
    if (std::abs(targets[j] - *target) < std::abs(targets[best] - *target)) best = j;
  }
  return best;
}

std::size_t mat_target_index(const MatTables& tables, std::optional<double> target, const std::string& source) {
  if (tables.targets.empty()) throw InputError(source + ": field 'C.wTarget' is empty");
  if (!target && tables.targets.size() > 1) {
    std::string columns;
    for (double w : tables.targets) columns += (columns.empty() ? "" : ", ") + format_double(w);
    throw InputError(source + ": holds " + std::to_string(tables.targets.size()) + " tables (wTarget = " + columns +
                     " rad/s); pick one with --target");
  }
  return nearest_target(tables.targets, target);
}

ControllerTable mat_table(const MatTables& tables, std::optional<double> target, const std::string& source) {
  return mat_column(tables, mat_target_index(tables, target, source), source);
}

}  // namespace ipwalk
