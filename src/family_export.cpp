// The family's exports (JSON, CSV, C99, .mat) and the independent re-proof of
// a family file.
#include <algorithm>
#include <sstream>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/engine.hpp"
#include "ipwalk/family.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {
namespace {

nlohmann::json optional_json(const std::optional<int>& x) { return x ? nlohmann::json(*x) : nlohmann::json(); }

nlohmann::json matrix_json(const SwitchingMatrix& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& row : m) {
    nlohmann::json r = nlohmann::json::array();
    for (const auto& s : row) r.push_back(optional_json(s));
    rows.push_back(r);
  }
  return rows;
}

nlohmann::json member_json(const FamilyMember& m) {
  const VerifyReport& r = m.design.certificate;
  nlohmann::json j = {{"name", m.design.name},
                      {"target", m.design.target},
                      {"certified", m.design.certified()},
                      {"goal_set", r.goal_set ? nlohmann::json(*r.goal_set) : nlohmann::json()},
                      {"max_steps_to_goal", optional_json(r.max_steps_to_goal)},
                      {"viable_set", r.viable_set},
                      {"safe_scale", m.design.safe_scale},
                      // Proved of the member under S x D' (D widened) or, resampled, of that table under S x D.
                      {"fall_free_scale", m.design.fall_free_scale ? nlohmann::json(*m.design.fall_free_scale) : nlohmann::json()},
                      {"nodes", m.design.table ? nlohmann::json(m.design.table->size()) : nlohmann::json()},
                      {"table", m.design.table ? table_to_json(*m.design.table) : nlohmann::json()},
                      {"seconds", m.design.seconds}};
  if (!m.design.note.empty()) j["note"] = m.design.note;
  return j;
}

/// Per cell of a verified table, the worst-case steps into `goal` (which must
/// be proved invariant: every cell meeting it fall-free and mapped inside it),
/// by the engine's set iteration on the verifier's cells.
std::optional<std::vector<std::optional<int>>> steps_into(const VerifyReport& r, const Range& goal) {
  std::vector<double> bounds = {r.cells.front().lo};
  for (const CellResult& c : r.cells) bounds.push_back(c.hi);
  TransitionTable loop(CellGrid(bounds), 1);
  std::vector<bool> in_goal(r.cells.size(), false);
  for (std::size_t i = 0; i < r.cells.size(); ++i) {
    const CellResult& c = r.cells[i];
    loop.set(static_cast<int>(i), 0, CellTransition{c.status == CellStatus::safe, c.next_lo, c.next_hi});
    in_goal[i] = c.lo >= goal[0] && c.hi <= goal[1];
    const bool stays = c.status == CellStatus::safe && c.next_lo >= goal[0] && c.next_hi <= goal[1];
    const bool meets = c.lo < goal[1] && c.hi > goal[0];  // these cells cover the goal set
    if (meets && !stays) return std::nullopt;
  }
  std::vector<std::optional<int>> out;
  for (int s : min_step_value(loop, in_goal)) out.push_back(s >= 0 ? std::optional<int>(s) : std::nullopt);
  return out;
}

const nlohmann::json& field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw InputError(where + ": missing key '" + key + "'");
  return j.at(key);
}

std::optional<Range> range_field(const nlohmann::json& j, const char* key, const std::string& where) {
  const nlohmann::json& v = field(j, key, where);
  if (v.is_null()) return std::nullopt;
  if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number() || !(v[0].get<double>() <= v[1].get<double>())) {
    throw InputError(where + ": '" + key + "' must be [lo, hi] with lo <= hi or null, got " + json_value_text(v));
  }
  return Range{v[0].get<double>(), v[1].get<double>()};
}

std::optional<int> count_field(const nlohmann::json& v, const std::string& where) {
  if (v.is_null()) return std::nullopt;
  if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() > 1000000) {
    throw InputError(where + ": expected a step count (0 to 10^6) or null, got " + json_value_text(v));
  }
  return v.get<int>();
}

struct ClaimedMember {
  std::string name;
  double target = 0.0;
  bool certified = false;
  std::optional<Range> goal;
  std::optional<int> max_steps;
  std::optional<ControllerTable> table;
};

std::vector<ClaimedMember> claimed_members(const Config& config, const nlohmann::json& family, const std::string& source) {
  const nlohmann::json& members = field(family, "members", source);
  if (!members.is_array() || members.empty() || members.size() > 256) {
    throw InputError(source + ": 'members' must be an array of 1 to 256 members");
  }
  std::vector<ClaimedMember> out;
  for (std::size_t k = 0; k < members.size(); ++k) {
    const std::string where = source + ": members[" + std::to_string(k) + "]";
    const nlohmann::json& m = members[k];
    ClaimedMember c;
    c.name = field(m, "name", where).is_string() ? m["name"].get<std::string>() : where;
    const nlohmann::json& t = field(m, "target", where);
    if (!t.is_number() || !(t.get<double>() >= 0.0 && t.get<double>() <= config.limits.speed_max)) {
      throw InputError(where + ": 'target' must be a speed in [0, speed_max], got " + json_value_text(t));
    }
    c.target = t.get<double>();
    if (!field(m, "certified", where).is_boolean()) throw InputError(where + ": 'certified' must be true or false");
    c.certified = m["certified"].get<bool>();
    c.goal = range_field(m, "goal_set", where);
    c.max_steps = count_field(field(m, "max_steps_to_goal", where), where + ".max_steps_to_goal");
    if (!field(m, "table", where).is_null()) {
      c.table = table_from_json(m["table"], where + ".table");
      c.table->check_limits(config.limits, where + ".table");
    }
    out.push_back(std::move(c));
  }
  return out;
}

SwitchingMatrix claimed_matrix(const nlohmann::json& family, std::size_t n, const std::string& source) {
  const nlohmann::json& steps = field(field(family, "switching", source), "steps", source + ": switching");
  if (!steps.is_array() || steps.size() != n) throw InputError(source + ": switching.steps must have one row per member");
  SwitchingMatrix m(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!steps[i].is_array() || steps[i].size() != n) {
      throw InputError(source + ": switching.steps[" + std::to_string(i) + "] must have one entry per member");
    }
    for (std::size_t j = 0; j < n; ++j) {
      m[i].push_back(count_field(steps[i][j], source + ": switching.steps[" + std::to_string(i) + "][" + std::to_string(j) + "]"));
    }
  }
  return m;
}

/// The 2-D table of the robot: every member sampled on the common grid.
nlohmann::json grid_json(const Family& f) {
  nlohmann::json p = nlohmann::json::array(), phi = nlohmann::json::array();
  for (const FamilyMember& m : f.members) {
    p.push_back(m.sampled.push_off());
    phi.push_back(m.sampled.step_angle());
  }
  return {{"omega", f.speeds}, {"p", p}, {"phi", phi}};
}

/// The config with D as the file says its members were designed: D widened
/// by a non-negative amount below 1e-6 in every error.
Config designed_config(const Config& config, const nlohmann::json& family, const std::string& source) {
  const nlohmann::json& d = field(field(family, "certificate", source), "designed_under", source + ": certificate");
  Config widened = config;
  const std::pair<const char*, double*> keys[] = {{"leg_length", &widened.disturbance.leg_length},
                                                  {"push_off", &widened.disturbance.push_off},
                                                  {"step_angle", &widened.disturbance.step_angle},
                                                  {"speed", &widened.disturbance.speed}};
  for (const auto& [key, value] : keys) {
    const nlohmann::json& v = field(d, key, source + ": certificate.designed_under");
    const double x = v.is_number() ? v.get<double>() : -1.0;
    if (!(x >= *value && x - *value < 1e-6)) {
      throw InputError(source + ": certificate.designed_under." + key + " = " + json_value_text(v) +
                       " is not the config's error " + std::to_string(*value) + " widened by less than 1e-6: the family "
                       "was designed for another disturbance box");
    }
    *value = x;
  }
  return widened;
}

/// The 2-D table must hold each member's nodes and lie within the widening
/// of the member's own table, rounding of the robot's interpolation included.
void check_grid(const Config& config, const Config& widened, const nlohmann::json& family,
                const std::vector<ClaimedMember>& members, const std::string& source, std::vector<std::string>& problems) {
  const nlohmann::json& grid = field(family, "grid", source);
  const auto numbers = [&](const nlohmann::json& v, const std::string& key) { return json_numbers(v, key, source); };
  const std::vector<double> omega = numbers(field(grid, "omega", source + ": grid"), "grid.omega");
  const nlohmann::json &p = field(grid, "p", source + ": grid"), &phi = field(grid, "phi", source + ": grid");
  if (!p.is_array() || !phi.is_array() || p.size() != members.size() || phi.size() != members.size()) {
    throw InputError(source + ": grid.p and grid.phi need one row per member");
  }
  const double widening = std::min(widened.disturbance.push_off - config.disturbance.push_off,
                                   widened.disturbance.step_angle - config.disturbance.step_angle);
  for (std::size_t j = 0; j < members.size(); ++j) {
    if (!members[j].table) continue;
    const std::string at = "[" + std::to_string(j) + "]";
    const std::vector<double> pj = numbers(p[j], "grid.p" + at), phij = numbers(phi[j], "grid.phi" + at);
    if (pj.size() != omega.size() || phij.size() != omega.size()) throw InputError(source + ": grid rows need one value per grid speed");
    double error = 0.0, largest = 0.0;
    for (std::size_t i = 0; i < omega.size(); ++i) {
      error = std::max(error, sampling_error(*members[j].table, omega[i], Control<double>{pj[i], phij[i]}));
      largest = std::max({largest, std::abs(pj[i]), std::abs(phij[i])});
    }
    const bool sorted = std::is_sorted(omega.begin(), omega.end());
    if (!sorted || !holds_nodes(omega, *members[j].table) || !(error + interpolation_rounding(largest) <= widening)) {
      problems.push_back(members[j].name + ": its row of the 2-D table is not its table within the widening " +
                         std::to_string(widening));
    }
  }
}

}  // namespace

nlohmann::json to_json(const Family& f) {
  nlohmann::json members = nlohmann::json::array();
  for (const FamilyMember& m : f.members) members.push_back(member_json(m));
  nlohmann::json plans = nlohmann::json::array();
  for (const SwitchPlan& p : f.plans) {
    plans.push_back({{"from", p.from}, {"to", p.to}, {"route", p.route}, {"steps", p.steps}, {"direct", optional_json(p.direct)}});
  }
  const int cells = f.members.empty() ? 0 : static_cast<int>(f.members.front().design.certificate.cells.size());
  nlohmann::json j = export_header("ipwalk-family");
  j.update(nlohmann::json{{"config", to_json(f.config)},
          {"members", members},
          {"grid", grid_json(f)},
          {"switching",
           {{"steps", matrix_json(f.steps)},
            {"meaning", "steps[i][j]: proved worst-case steps under member j from every speed of member i's goal set "
                        "into member j's goal set, never falling; null = not proved (never)"}}},
          {"plans", plans},
          {"certificate",
           {{"method", "each member certified by outward-rounded interval arithmetic under D widened by "
                       "'designed_under', then sampled on the family grid, which holds its nodes; the sampling and the "
                       "robot's rounding move its controls by at most 'resampling_error' <= the widening"},
            {"disturbance", to_json(f.config.disturbance)},
            {"designed_under", to_json(f.designed_under)},
            {"resampling_error", f.resampling_error},
            {"verify_cells", cells},
            {"complete", f.complete()}}},
          {"seconds", f.seconds}});
  return j;
}

std::string family_to_csv(const Family& f) {
  std::ostringstream out;
  out.precision(17);
  out << "omega";
  for (std::size_t j = 0; j < f.members.size(); ++j) out << ",p_" << j;
  for (std::size_t j = 0; j < f.members.size(); ++j) out << ",phi_" << j;
  out << "\n";
  for (std::size_t i = 0; i < f.speeds.size(); ++i) {
    out << f.speeds[i];
    for (const FamilyMember& m : f.members) out << "," << m.sampled.push_off()[i];
    for (const FamilyMember& m : f.members) out << "," << m.sampled.step_angle()[i];
    out << "\n";
  }
  return out.str();
}

std::string switching_to_csv(const Family& f) {
  std::ostringstream out;
  out.precision(17);
  out << "member,name,target,goal_lo,goal_hi,max_steps_to_goal";
  for (std::size_t j = 0; j < f.members.size(); ++j) out << ",to_" << j;
  out << "\n";
  for (std::size_t i = 0; i < f.members.size(); ++i) {
    const VerifyReport& r = f.members[i].design.certificate;
    out << i << "," << f.members[i].design.name << "," << f.members[i].design.target << ",";
    out << (r.goal_set ? std::to_string((*r.goal_set)[0]) + "," + std::to_string((*r.goal_set)[1]) : std::string(","));
    out << "," << (r.max_steps_to_goal ? std::to_string(*r.max_steps_to_goal) : "never");
    for (const auto& s : f.steps[i]) out << "," << (s ? std::to_string(*s) : "never");
    out << "\n";
  }
  return out.str();
}

std::string family_to_c_header(const Family& f, const std::string& symbol) {
  std::string guard = symbol;
  for (char& ch : guard) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  const std::size_t n = f.speeds.size(), k = f.members.size();
  std::ostringstream out;
  out.precision(17);
  out << "/* " << f.config.name << ": a family of " << k << " controllers, generated by ipwalk. Dependency-free C99.\n"
      << " * " << (f.complete() ? "Every member certified and every switch proved" : "NOT complete: see family.json")
      << " for the disturbance box: |dp| <= " << f.config.disturbance.push_off << " kg m/s, |dphi| <= "
      << f.config.disturbance.step_angle << " rad, |dl| <= " << f.config.disturbance.leg_length << " m, |dw| <= "
      << f.config.disturbance.speed << " rad/s.\n"
      << " * " << symbol << "_control(member, measured speed [rad/s], &push_off [kg m/s], &step_angle [rad]):\n"
      << " * member's table, linear interpolation, clamped at the ends; returns -1 for an unknown member.\n"
      << " * " << symbol << "_switch_steps[i][j]: walking under member j from anywhere in member i's goal set,\n"
      << " * the walker is inside member j's goal set after this many steps (worst case), never falling;\n"
      << " * -1 = not proved: do not switch directly. */\n"
      << "#ifndef " << guard << "_H\n#define " << guard << "_H\n\n"
      << "#define " << guard << "_MEMBERS " << k << "\n#define " << guard << "_NODES " << n << "\n";
  std::vector<double> targets;
  for (const FamilyMember& m : f.members) targets.push_back(m.design.target);
  out << "static const double " << symbol << "_speed[" << n << "] = " << c_initializer(f.speeds, "") << ";\n";
  out << "static const double " << symbol << "_target[" << k << "] = " << c_initializer(targets, "") << ";\n";
  out << "/* goal sets [lo, hi], rad/s ({-1, -1}: none) */\n";
  out << "static const double " << symbol << "_goal_set[" << k << "][2] = {";
  for (std::size_t j = 0; j < k; ++j) {
    const std::optional<Range>& g = f.members[j].design.certificate.goal_set;
    out << "\n    {" << (g ? (*g)[0] : -1.0) << ", " << (g ? (*g)[1] : -1.0) << "}" << (j + 1 < k ? "," : "");
  }
  out << "\n};\n";
  const auto table = [&](const char* name, auto column) {
    out << "static const double " << symbol << "_" << name << "[" << k << "][" << n << "] = {";
    for (std::size_t j = 0; j < k; ++j) out << "\n    " << c_initializer(column(f.members[j]), "    ") << (j + 1 < k ? "," : "");
    out << "\n};\n";
  };
  table("push_off", [](const FamilyMember& m) { return m.sampled.push_off(); });
  table("step_angle", [](const FamilyMember& m) { return m.sampled.step_angle(); });
  out << "static const int " << symbol << "_switch_steps[" << k << "][" << k << "] = {";
  for (std::size_t i = 0; i < k; ++i) {
    out << "\n    {";
    for (std::size_t j = 0; j < k; ++j) out << (f.steps[i][j] ? *f.steps[i][j] : -1) << (j + 1 < k ? ", " : "");
    out << "}" << (i + 1 < k ? "," : "");
  }
  out << "\n};\n\n"
      << c_control_function(symbol + "_member_control", "int member, ", symbol + "_speed", symbol + "_push_off[member]",
                            symbol + "_step_angle[member]", guard + "_NODES")
      << "\nstatic inline int " << symbol << "_control(int member, double measured, double* push_off, double* step_angle) {\n"
      << "  if (member < 0 || member >= " << guard << "_MEMBERS) return -1;\n"
      << "  " << symbol << "_member_control(member, measured, push_off, step_angle);\n"
      << "  return 0;\n}\n\n#endif\n";
  return out.str();
}

MatTables family_to_mat(const Family& f) {
  MatTables t;
  t.speeds = f.speeds;
  for (const FamilyMember& m : f.members) {
    t.targets.push_back(m.design.target);
    t.push_off.push_back(m.sampled.push_off());
    t.step_angle.push_back(m.sampled.step_angle());
  }
  return t;
}

FamilyCheck verify_family(const Config& config, const nlohmann::json& family, const std::string& source,
                          const VerifyOptions& options) {
  if (!family.is_object() || family.value("format", std::string()) != "ipwalk-family") {
    throw InputError(source + ": not a family file (expected \"format\": \"ipwalk-family\")");
  }
  const std::vector<ClaimedMember> members = claimed_members(config, family, source);
  const std::size_t n = members.size();
  const SwitchingMatrix claimed = claimed_matrix(family, n, source);
  const Config widened = designed_config(config, family, source);
  FamilyCheck check;
  check.certificates.resize(n);
  VerifyOptions one = options;
  if (one.cells <= 0) one.cells = config.verify_cells;
  one.threads = 1;  // one member per thread
  detail::parallel_for(n, options.threads, [&](std::size_t j) {
    if (members[j].table) check.certificates[j] = verify(widened, *members[j].table, members[j].target, one);
  });
  check_grid(config, widened, family, members, source, check.problems);
  // Per member, the steps of every fresh cell into the claimed goal set.
  std::vector<std::optional<std::vector<std::optional<int>>>> into(n);
  for (std::size_t j = 0; j < n; ++j) {
    const ClaimedMember& m = members[j];
    const VerifyReport& r = check.certificates[j];
    if (m.certified && !r.certified) check.problems.push_back(m.name + ": claimed certified, not proved so");
    if (!r.certified || !m.goal) continue;
    into[j] = steps_into(r, *m.goal);
    if (!into[j]) {
      check.problems.push_back(m.name + ": the claimed goal set is not proved invariant");
      continue;
    }
    const std::optional<int> worst = worst_steps_from({0.0, config.limits.speed_max}, r.cells, *into[j]);
    if (m.max_steps && (!worst || *worst > *m.max_steps)) {
      check.problems.push_back(m.name + ": claimed " + std::to_string(*m.max_steps) + " worst-case steps into its goal set, " +
                               (worst ? "proved " + std::to_string(*worst) : std::string("not proved")));
    }
  }
  check.steps.assign(n, std::vector<std::optional<int>>(n));
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      if (members[i].goal && into[j]) check.steps[i][j] = worst_steps_from(*members[i].goal, check.certificates[j].cells, *into[j]);
      if (claimed[i][j] && (!check.steps[i][j] || *check.steps[i][j] > *claimed[i][j])) {
        check.problems.push_back("switching.steps[" + std::to_string(i) + "][" + std::to_string(j) + "]: claimed " +
                                 std::to_string(*claimed[i][j]) + ", " +
                                 (check.steps[i][j] ? "proved " + std::to_string(*check.steps[i][j]) : "not proved"));
      }
    }
  }
  return check;
}

}  // namespace ipwalk
