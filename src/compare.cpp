#include "ipwalk/compare.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "ipwalk/design.hpp"
#include "ipwalk/nlp.hpp"

namespace ipwalk {

MethodMeasure measure(const Config& config, const ControllerTable& table, double target, const std::string& method,
                      double design_seconds, const CompareOptions& options) {
  const Deadline limit(options.time_limit, "compare");
  MethodMeasure m;
  m.method = method;
  m.available = true;
  m.design_seconds = design_seconds;
  VerifyOptions v;
  v.cells = config.verify_cells;
  v.threads = options.threads;
  v.time_limit = limit.seconds_left();
  v.progress = options.progress;
  const VerifyReport r = verify(config, table, target, v);
  m.certified = r.certified;
  m.safe_fraction = r.safe_fraction;
  m.fails_fraction = r.fails_fraction;
  m.unknown_fraction = r.unknown_fraction;
  m.goal_set = r.goal_set;
  m.max_steps_to_goal = r.max_steps_to_goal;
  SimulateOptions s = options.simulate;
  s.threads = options.threads;
  const SimulationReport sim = simulate(config, table, s);
  m.mc_falls = sim.falls;
  m.mc_steps = sim.steps;
  m.paper_goal_set = paper_check(config, table, target).goal_set;
  if (options.markov_bins > 0) {
    MarkovOptions chain;
    chain.bins = options.markov_bins;
    chain.goal_set = r.goal_set ? r.goal_set : m.paper_goal_set;  // the certified one, else the paper's
    chain.threads = options.threads;
    chain.time_limit = limit.seconds_left();
    chain.progress = options.progress;
    const MarkovReport x = markov(config, table, chain);
    m.steps_to_fall = x.mean_steps_to_fall;
    if (chain.goal_set) m.steps_to_goal = x.mean_steps_to_goal;
  }
  return m;
}

std::vector<TargetComparison> compare(const Config& config, const CompareOptions& options,
                                      const std::vector<ControllerTable>& extra, const std::string& extra_name) {
  if (!extra.empty() && extra.size() != config.targets.size()) {
    throw InputError("compare: need one extra table per target (" + std::to_string(config.targets.size()) + "), got " +
                     std::to_string(extra.size()));
  }
  const Deadline limit(options.time_limit, "compare");
  DesignOptions d;
  d.threads = options.threads;
  const DesignReport engine = design(config, config.targets, d);
  // The parts share what is left of the time limit.
  CompareOptions part = options;
  std::vector<TargetComparison> out;
  for (std::size_t k = 0; k < config.targets.size(); ++k) {
    const double target = config.targets[k];
    const DesignedController& e = engine.controllers[k];
    TargetComparison c;
    c.name = e.name;
    c.target = target;
    if (e.table) {
      part.time_limit = limit.seconds_left();
      c.methods.push_back(measure(config, *e.table, target, "engine", e.seconds, part));
    } else {
      MethodMeasure none;
      none.method = "engine";
      none.note = e.note;
      none.design_seconds = e.seconds;
      c.methods.push_back(none);
    }
    NlpOptions nlp_options;
    nlp_options.time_limit = limit.seconds_left();
    nlp_options.progress = options.progress;
    const NlpTable nlp = design_nlp(config, target, options.points > 0 ? options.points : config.table_points, nlp_options);
    if (const auto table = nlp.table()) {
      part.time_limit = limit.seconds_left();
      c.methods.push_back(measure(config, *table, target, "NLP", nlp.seconds, part));
      std::size_t failed = 0;
      for (const NlpPoint& p : nlp.points) failed += !p.solved;
      if (failed) c.methods.back().note = std::to_string(failed) + " NLP points failed and were left out";
    } else {
      MethodMeasure none;
      none.method = "NLP";
      none.note = "fewer than two NLP points solved";
      none.design_seconds = nlp.seconds;
      c.methods.push_back(none);
    }
    part.time_limit = limit.seconds_left();
    if (!extra.empty()) c.methods.push_back(measure(config, extra[k], target, extra_name, 0.0, part));
    out.push_back(std::move(c));
  }
  return out;
}

nlohmann::json to_json(const std::vector<TargetComparison>& comparisons, const std::string& config_label) {
  nlohmann::json targets = nlohmann::json::array();
  for (const TargetComparison& c : comparisons) targets.push_back(to_json(c));
  return {{"config", config_label}, {"targets", targets}};
}

nlohmann::json to_json(const TargetComparison& c) {
  nlohmann::json j = {{"name", c.name}, {"target", c.target}};
  for (const MethodMeasure& m : c.methods) {
    const auto range = [](const std::optional<Range>& r) { return r ? nlohmann::json(*r) : nlohmann::json(); };
    nlohmann::json mj = {{"certified", m.certified},
                         {"safe_fraction", m.safe_fraction},
                         {"fails_fraction", m.fails_fraction},
                         {"unknown_fraction", m.unknown_fraction},
                         {"goal_set", range(m.goal_set)},
                         {"goal_set_width", m.goal_set ? nlohmann::json((*m.goal_set)[1] - (*m.goal_set)[0]) : nlohmann::json()},
                         {"max_steps_to_goal", m.max_steps_to_goal ? nlohmann::json(*m.max_steps_to_goal) : nlohmann::json()},
                         {"mc_falls", m.mc_falls},
                         {"mc_steps", m.mc_steps},
                         {"design_seconds", m.design_seconds},
                         {"paper_goal_set", range(m.paper_goal_set)},
                         {"steps_to_fall", m.steps_to_fall ? to_json(*m.steps_to_fall) : nlohmann::json()},
                         {"steps_to_goal", m.steps_to_goal ? to_json(*m.steps_to_goal) : nlohmann::json()}};
    if (!m.available) mj["available"] = false;
    if (!m.note.empty()) mj["note"] = m.note;
    const std::string key = m.method == "engine" ? "engine" : m.method == "NLP" ? "nlp" : "table";
    j[key] = mj;
    if (key == "table") j["table_name"] = m.method;
  }
  return j;
}

std::string to_markdown(const TargetComparison& c) {
  std::ostringstream out;
  char buf[128];
  std::snprintf(buf, sizeof buf, "### %s (target %.3f rad/s)\n\n", c.name.c_str(), c.target);
  out << buf << "| metric |";
  for (const MethodMeasure& m : c.methods) out << " " << m.method << " |";
  out << "\n|---|";
  for (std::size_t i = 0; i < c.methods.size(); ++i) out << "---|";
  out << "\n";
  const auto row = [&](const std::string& label, auto cell) {
    out << "| " << label << " |";
    for (const MethodMeasure& m : c.methods) out << " " << (m.available ? cell(m) : std::string("n/a")) << " |";
    out << "\n";
  };
  const auto fmt = [](const char* f, double x) {
    char b[64];
    std::snprintf(b, sizeof b, f, x);
    return std::string(b);
  };
  row("certified over all of `[0, speed_max]`", [](const MethodMeasure& m) { return std::string(m.certified ? "yes" : "no"); });
  row("share of speed range proved safe / refuted / unknown", [&](const MethodMeasure& m) {
    return fmt("%.1f", 100 * m.safe_fraction) + " / " + fmt("%.1f", 100 * m.fails_fraction) + " / " +
           fmt("%.1f", 100 * m.unknown_fraction) + " %";
  });
  row("certified goal-set width (rad/s)", [&](const MethodMeasure& m) {
    return m.goal_set ? fmt("%.3f", (*m.goal_set)[1] - (*m.goal_set)[0]) + " [" + fmt("%.3f", (*m.goal_set)[0]) + ", " +
                            fmt("%.3f", (*m.goal_set)[1]) + "]"
                      : std::string("none");
  });
  row("worst-case steps to the goal set", [](const MethodMeasure& m) {
    return m.max_steps_to_goal ? std::to_string(*m.max_steps_to_goal) : std::string("none");
  });
  row("falls in the Monte Carlo test", [](const MethodMeasure& m) {
    return std::to_string(m.mc_falls) + " in " + std::to_string(m.mc_steps) + " steps";
  });
  const auto bounds = [&](const std::optional<MarkovBounds>& b) {
    if (!b) return std::string("n/a");
    const auto number = [&](double x) { return std::isnan(x) ? std::string("unknown") : std::isinf(x) ? std::string("inf") : fmt("%.4g", x); };
    return "[" + number(b->lower) + ", " + number(b->upper) + "] (" + number(b->estimate) + ")";
  };
  row("expected steps between falls, proved [lower, upper] (estimate)",
      [&](const MethodMeasure& m) { return bounds(m.steps_to_fall); });
  row("expected steps to the goal set, proved [lower, upper] (estimate)",
      [&](const MethodMeasure& m) { return bounds(m.steps_to_goal); });
  row("design time (s)", [&](const MethodMeasure& m) { return fmt("%.3f", m.design_seconds); });
  row("paper's sampled goal set (not a proof)", [&](const MethodMeasure& m) {
    return m.paper_goal_set ? "[" + fmt("%.3f", (*m.paper_goal_set)[0]) + ", " + fmt("%.3f", (*m.paper_goal_set)[1]) + "]"
                            : std::string("none");
  });
  for (const MethodMeasure& m : c.methods)
    if (!m.note.empty()) out << "\n" << m.method << ": " << m.note << "\n";
  return out.str();
}

}  // namespace ipwalk
