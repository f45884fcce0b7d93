// The Python module `ipwalk._ipwalk` (pybind11): a thin layer over the
// library. Every report comes back as the very JSON the CLI writes (the
// library's to_json functions), converted to Python objects; long calls run
// without the GIL. The Python package `ipwalk` (python/ipwalk/__init__.py)
// wraps these with numpy broadcasting and file-or-table arguments.
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "ipwalk/advice.hpp"
#include "ipwalk/compare.hpp"
#include "ipwalk/design.hpp"
#include "ipwalk/family.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/limits.hpp"
#include "ipwalk/markov.hpp"
#include "ipwalk/robustness.hpp"
#include "ipwalk/nlp.hpp"
#include "ipwalk/simulate.hpp"
#include "ipwalk/verify.hpp"
#include "ipwalk/version.hpp"

namespace py = pybind11;
using namespace ipwalk;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// A parameter set and the name it was loaded under (the "config" field of
/// the CLI's reports).
struct PyConfig {
  Config config;
  std::string source;
};

/// nlohmann::json -> Python object (dict, list, str, int, float, bool, None).
py::object to_python(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null: return py::none();
    case nlohmann::json::value_t::boolean: return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer: return py::int_(j.get<std::int64_t>());
    case nlohmann::json::value_t::number_unsigned: return py::int_(j.get<std::uint64_t>());
    case nlohmann::json::value_t::number_float: return py::float_(j.get<double>());
    case nlohmann::json::value_t::string: return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list out;
      for (const auto& v : j) out.append(to_python(v));
      return out;
    }
    case nlohmann::json::value_t::object: {
      py::dict out;
      for (const auto& [k, v] : j.items()) out[py::str(k)] = to_python(v);
      return out;
    }
    default: throw InputError("cannot convert a JSON value of this type to Python");
  }
}

/// Python object -> nlohmann::json via the json module (the input side only:
/// configs given as dicts, tables given as dicts).
nlohmann::json from_python(const py::handle& object, const std::string& what) {
  try {
    return nlohmann::json::parse(py::module_::import("json").attr("dumps")(object).cast<std::string>());
  } catch (const py::error_already_set& e) {
    // The exception's own message, one line (what() appends the traceback).
    throw InputError(what + ": not representable as JSON (" + py::str(e.value()).cast<std::string>() + ")");
  }
}

std::vector<double> to_vector(const Array& a) { return {a.data(), a.data() + a.size()}; }

Array to_array(const std::vector<double>& v) {
  Array out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

/// The step map over flat arrays of equal length; the package broadcasts.
py::dict step_arrays(const PyConfig& c, const Array& omega, const Array& p, const Array& phi, const Array& l) {
  const auto n = omega.size();
  if (p.size() != n || phi.size() != n || l.size() != n) throw InputError("step: arrays of different lengths");
  Array minus(n), plus(n), next(n), margins({n, static_cast<py::ssize_t>(kFailureModeCount)});
  std::vector<int> mode(static_cast<std::size_t>(n));
  {
    py::gil_scoped_release release;
    const double *w = omega.data(), *pp = p.data(), *a = phi.data(), *ll = l.data();
    double *m = minus.mutable_data(), *q = plus.mutable_data(), *x = next.mutable_data(), *g = margins.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) {
      const Step<double> s = step(w[i], pp[i], a[i], ll[i], c.config.walker);
      m[i] = s.speed_minus;
      q[i] = s.speed_plus;
      x[i] = s.speed_next;
      for (std::size_t k = 0; k < kFailureModeCount; ++k) g[i * static_cast<py::ssize_t>(kFailureModeCount) + k] = s.margins[k];
      const auto f = first_failure(s);
      mode[static_cast<std::size_t>(i)] = f ? static_cast<int>(*f) : -1;
    }
  }
  py::dict out;
  out["omega_minus"] = minus;
  out["omega_plus"] = plus;
  out["omega_next"] = next;
  out["margins"] = margins;
  out["mode_index"] = py::array_t<int>(static_cast<py::ssize_t>(mode.size()), mode.data());
  return out;
}

void bind_config(py::module_& m) {
  py::class_<PyConfig>(m, "Config", "A validated parameter set (walker, limits, disturbance box D, targets).")
      .def_property_readonly("source", [](const PyConfig& c) { return c.source; }, "the file (or '<dict>') it came from")
      .def_property_readonly("name", [](const PyConfig& c) { return c.config.name; })
      .def_property_readonly("targets", [](const PyConfig& c) { return c.config.targets; }, "target speeds, rad/s")
      .def_property_readonly("leg_length", [](const PyConfig& c) { return c.config.walker.leg_length; }, "m")
      .def_property_readonly("speed_max", [](const PyConfig& c) { return c.config.limits.speed_max; }, "rad/s")
      .def_property_readonly("push_off_max", [](const PyConfig& c) { return c.config.limits.push_off_max; }, "kg m/s")
      .def_property_readonly("step_angle_max", [](const PyConfig& c) { return c.config.limits.step_angle_max; }, "rad")
      .def("to_dict", [](const PyConfig& c) { return to_python(to_json(c.config)); },
           "The config as a dict with the parameter file's keys (name, walker, limits, disturbance with leg_length, "
           "push_off, step_angle, speed, targets, table_points, verify, engine), as in an exported table's "
           "\"config\" field; config_from_dict reads it back.")
      .def_property_readonly("disturbance", [](const PyConfig& c) { return to_python(to_json(c.config.disturbance)); },
                             "the half-widths of D: leg_length (m), push_off (kg m/s), step_angle (rad), speed (rad/s)")
      .def_property_readonly("warnings", [](const PyConfig& c) { return implausible_values(c.config); },
                             "implausible values (a unit mistake?), one message each: what the CLI warns about")
      .def("__repr__", [](const PyConfig& c) { return "<ipwalk.Config " + c.config.name + " from " + c.source + ">"; });
  m.def("load_config", [](const std::string& path) { return PyConfig{load_config(path), path}; }, py::arg("path"),
        "Reads and validates a YAML parameter file (raises InputError naming the file, key and value).");
  m.def(
      "config_from_dict",
      [](const py::dict& d, const std::string& source) {
        return PyConfig{parse_config(from_python(d, source).dump(), source), source};
      },
      py::arg("values"), py::arg("source") = "<dict>",
      "A config from a dict with the keys of the YAML file (name, walker, limits, disturbance, targets, ...).");
}

void bind_table(py::module_& m) {
  py::class_<ControllerTable>(m, "Table", "A controller table: measured speed -> (push-off, step angle).")
      .def(py::init([](const Array& omega, const Array& p, const Array& phi) {
             return ControllerTable(to_vector(omega), to_vector(p), to_vector(phi), "table");
           }),
           py::arg("omega"), py::arg("p"), py::arg("phi"), "Nodes: measured speeds (rad/s), push-offs (kg m/s), step angles (rad).")
      .def_property_readonly("omega", [](const ControllerTable& t) { return to_array(t.speeds()); }, "rad/s")
      .def_property_readonly("p", [](const ControllerTable& t) { return to_array(t.push_off()); }, "kg m/s")
      .def_property_readonly("phi", [](const ControllerTable& t) { return to_array(t.step_angle()); }, "rad")
      .def("__len__", &ControllerTable::size)
      .def(
          "at",
          [](const ControllerTable& t, const Array& measured) {
            std::vector<double> p(static_cast<std::size_t>(measured.size())), phi(p.size());
            for (std::size_t i = 0; i < p.size(); ++i) {
              const Control<double> u = t.at(measured.data()[i]);
              p[i] = u.push_off;
              phi[i] = u.step_angle;
            }
            return py::make_tuple(to_array(p), to_array(phi));
          },
          py::arg("measured"), "Interpolated (clamped) commands at flat measured speeds: (p, phi) arrays.")
      .def("check_limits", [](const ControllerTable& t, const PyConfig& c, const std::string& source) { t.check_limits(c.config.limits, source); },
           py::arg("config"), py::arg("source") = "table", "Raises InputError if a command lies outside the config's limits.")
      .def("to_dict", [](const ControllerTable& t) { return to_python(table_to_json(t)); }, "{\"omega\", \"p\", \"phi\"} lists.");
  m.def("read_table", [](const std::string& path, std::optional<double> target) { return read_table(path, target); },
        py::arg("path"), py::arg("target") = py::none(),
        "Reads a .csv, .json or .mat table (for .mat: the column whose target is nearest to `target`).");
  m.def("table_from_dict", [](const py::dict& d, const std::string& source) { return table_from_json(from_python(d, source), source); },
        py::arg("values"), py::arg("source") = "<dict>", "A table from {\"omega\", \"p\", \"phi\"} (or such a dict under \"table\").");
  m.def("table_to_csv", &table_to_csv, py::arg("table"), "The CSV text (header omega,p,phi).");
  m.def("table_to_c_header",
        [](const ControllerTable& t, const std::string& symbol, const std::string& comment) {
          return table_to_c_header(t, symbol, comment);
        },
        py::arg("table"), py::arg("symbol"), py::arg("comment"), "A dependency-free C99 header with <symbol>_control().");
  m.def("write_text", &write_text, py::arg("path"), py::arg("text"));
  m.def("write_mat", [](const std::string& path, const ControllerTable& t, double target) {
        MatTables mat;
        mat.speeds = t.speeds();
        mat.targets = {target};
        mat.push_off = {t.push_off()};
        mat.step_angle = {t.step_angle()};
        write_mat(path, mat);
      },
        py::arg("path"), py::arg("table"), py::arg("target"), "A .mat file in the paper's layout (struct C).");
}

/// Runs `work` without the GIL and converts its JSON.
template <typename Work>
py::object released(Work&& work) {
  nlohmann::json j;
  {
    py::gil_scoped_release release;
    j = work();
  }
  return to_python(j);
}

void bind_verify_simulate(py::module_& m) {
  m.def(
      "verify",
      [](const PyConfig& c, const ControllerTable& table, double target, std::optional<int> cells, std::uint64_t seed,
         int threads) {
        VerifyOptions o;
        o.cells = cells.value_or(c.config.verify_cells);
        o.seed = seed;
        o.threads = threads;
        return released([&] { return to_json(verify(c.config, table, target, o)); });
      },
      py::arg("config"), py::arg("table"), py::arg("target"), py::arg("cells") = py::none(), py::arg("seed") = 1,
      py::arg("threads") = 0, "The certified verifier; the dict of `ipwalk verify --json`.");
  m.def(
      "simulate",
      [](const PyConfig& c, const ControllerTable& table, int runs, int steps, std::uint64_t seed, int threads) {
        const SimulateOptions o{runs, steps, seed, threads};
        return released([&] { return to_json(simulate(c.config, table, o)); });
      },
      py::arg("config"), py::arg("table"), py::arg("runs") = 1000, py::arg("steps") = 1000, py::arg("seed") = 1,
      py::arg("threads") = 0, "The paper's Monte Carlo test; the dict of `ipwalk simulate --json`.");
  m.def(
      "paper_check",
      [](const PyConfig& c, const ControllerTable& table, double target) {
        return released([&] { return to_json(paper_check(c.config, table, target)); });
      },
      py::arg("config"), py::arg("table"), py::arg("target"),
      "The paper's sampling check of the grid points (not a proof); the dict of `ipwalk paper-check --json`.");
}

void bind_design(py::module_& m) {
  m.def(
      "design",
      [](const PyConfig& c, const std::vector<double>& targets, std::optional<int> max_steps,
         std::optional<int> max_nodes, bool certify_front, bool steps_bound, int threads, const std::string& objective,
         std::optional<double> safe_scale, std::optional<double> max_slope_push_off,
         std::optional<double> max_slope_step_angle) {
        DesignOptions o;
        o.max_steps = max_steps;
        o.max_nodes = max_nodes;
        o.certify_front = certify_front;
        o.steps_bound = steps_bound;
        o.threads = threads;
        if (objective != "radius" && objective != "width") {
          throw InputError("design: objective must be 'radius' or 'width', got '" + objective + "'");
        }
        o.objective = objective == "width" ? GoalMeasure::width : GoalMeasure::radius;
        o.safe_scale = safe_scale;
        o.max_slope = SlopeLimits{max_slope_push_off, max_slope_step_angle};
        return released([&] {
          const DesignReport report = design(c.config, targets, o);
          nlohmann::json exports = nlohmann::json::array();
          for (const DesignedController& d : report.controllers) {
            if (d.table) exports.push_back(to_json(d, c.config));
          }
          return nlohmann::json{{"report", to_json(report, c.source)}, {"exports", exports}};
        });
      },
      py::arg("config"), py::arg("targets") = std::vector<double>{}, py::arg("max_steps") = 3,
      py::arg("max_nodes") = py::none(), py::arg("certify_front") = false, py::arg("steps_bound") = false,
      py::arg("threads") = 0, py::arg("objective") = "radius", py::arg("safe_scale") = py::none(),
      py::arg("max_slope_push_off") = py::none(), py::arg("max_slope_step_angle") = py::none(),
      "`ipwalk design`: {\"report\": report.json, \"exports\": [each <name>.json]} (max_steps=None: any finite "
      "count; safe_scale=None: auto).");
  m.def(
      "limits",
      [](const PyConfig& c, const std::vector<double>& targets, int steps, int threads) {
        if (steps < 0 || steps > 20) throw InputError("limits: steps must be in 1..20 (0: none), got " + std::to_string(steps));
        LimitsOptions o;
        o.steps = steps;
        o.threads = threads;
        return released([&] { return to_json(limits(c.config, targets, o)); });
      },
      py::arg("config"), py::arg("targets") = std::vector<double>{}, py::arg("steps") = 0, py::arg("threads") = 0,
      "Proved lower and certified upper bounds on the goal set; the dict of `ipwalk limits --json` "
      "(steps=K: also the bound of goal sets entered within K worst-case steps, `--steps K`).");
  m.def(
      "markov",
      [](const PyConfig& c, const ControllerTable& t, std::optional<double> target, int bins, double scale,
         const std::string& distribution, int threads) {
        MarkovOptions o;
        o.bins = bins;
        o.scale = scale;
        o.distribution = markov_distribution_from_string(distribution);
        o.target = target;
        o.threads = threads;
        check(o);
        return released([&] { return to_json(markov(c.config, t, o)); });
      },
      py::arg("config"), py::arg("table"), py::arg("target") = py::none(), py::arg("bins") = 2000,
      py::arg("scale") = 1.0, py::arg("distribution") = "paper", py::arg("threads") = 0,
      "Proved bounds on the fall rate from an interval Markov chain; the dict of `ipwalk markov --json`.");
  m.def(
      "robustness",
      [](const PyConfig& c, const std::vector<std::pair<std::string, ControllerTable>>& tables,
         const std::vector<double>& scales, int bins, const std::string& distribution, const std::vector<double>& targets) {
        RobustnessOptions o;
        if (!scales.empty()) o.scales = scales;
        o.markov.bins = bins;
        o.markov.distribution = markov_distribution_from_string(distribution);
        o.targets = targets;
        check(o.markov);
        return released([&] { return to_json(robustness(c.config, tables, o)); });
      },
      py::arg("config"), py::arg("tables"), py::arg("scales") = std::vector<double>{}, py::arg("bins") = 500,
      py::arg("distribution") = "paper", py::arg("targets") = std::vector<double>{},
      "markov's summary against the scale of D per (label, table), and the largest certified scale per target; "
      "the dict of `ipwalk robustness --json`.");
  m.def(
      "family",
      [](const PyConfig& c, const std::vector<double>& targets, const std::string& range, std::optional<int> max_steps,
         int threads) {
        FamilyOptions o;
        o.design.max_steps = max_steps;
        o.design.threads = threads;
        const std::vector<double> list = range.empty() ? targets : parse_target_range(range, c.config);
        return released([&] {
          nlohmann::json j = to_json(design_family(c.config, list, o));
          j["config_file"] = c.source;
          return j;
        });
      },
      py::arg("config"), py::arg("targets"), py::arg("range"), py::arg("max_steps") = 3, py::arg("threads") = 0,
      "`ipwalk family`: the dict of family.json (targets: a list, or range 'LO:HI:N' when not empty).");
  m.def(
      "nlp",
      [](const PyConfig& c, std::optional<int> points, int processes) {
        NlpOptions o;
        o.processes = processes;
        return released([&] {
          std::vector<NlpTable> tables;
          for (double t : c.config.targets) tables.push_back(design_nlp(c.config, t, points.value_or(c.config.table_points), o));
          return to_json(tables, c.source);
        });
      },
      py::arg("config"), py::arg("points") = py::none(), py::arg("processes") = 0,
      "The paper's NLP design, one table per target; the dict of `ipwalk nlp`'s report.json.");
  m.def(
      "compare",
      [](const PyConfig& c, const std::string& table_path, int runs, int steps, std::uint64_t seed, int threads) {
        CompareOptions o;
        o.simulate = SimulateOptions{runs, steps, seed, 0};
        o.threads = threads;
        std::vector<ControllerTable> extra;
        for (std::size_t k = 0; !table_path.empty() && k < c.config.targets.size(); ++k) {
          extra.push_back(read_table(table_path, c.config.targets[k]));
          extra.back().check_limits(c.config.limits, table_path);
        }
        const std::string name = table_path.substr(table_path.find_last_of('/') + 1);
        return released([&] { return to_json(compare(c.config, o, extra, name), c.source); });
      },
      py::arg("config"), py::arg("table") = "", py::arg("runs") = 1000, py::arg("steps") = 1000, py::arg("seed") = 1,
      py::arg("threads") = 0, "Engine vs NLP (vs a table file) on the same measure; the dict of `ipwalk compare --json`.");
}

}  // namespace

PYBIND11_MODULE(_ipwalk, m) {
  m.doc() = "ipwalk: certified robust speed controllers for inverted-pendulum walking (C++ core)";
  m.attr("__version__") = std::string(ipwalk::version);
  py::register_exception<InputError>(m, "InputError", PyExc_ValueError);
  py::list modes;
  for (FailureMode f : kFailureModes) modes.append(std::string(to_string(f)));
  m.attr("FAILURE_MODES") = modes;
  bind_config(m);
  bind_table(m);
  m.def("_step", &step_arrays, py::arg("config"), py::arg("omega"), py::arg("p"), py::arg("phi"), py::arg("l"));
  bind_verify_simulate(m);
  bind_design(m);
}
