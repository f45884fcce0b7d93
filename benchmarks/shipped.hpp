// The benchmarks' shared inputs: the shipped configs and the engine's
// certified table for ranger-paper's medium target, each made once.
#pragma once

#include <string>

#include "ipwalk/design.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk::bench {

inline const Config& paper() {
  static const Config c = load_config(std::string(IPWALK_SOURCE_DIR) + "/grids/ranger-paper.yaml");
  return c;
}

inline const Config& code() {
  static const Config c = load_config(std::string(IPWALK_SOURCE_DIR) + "/grids/ranger-code.yaml");
  return c;
}

/// A certified table for the medium target (designed once, reused).
inline const ControllerTable& designed_table() {
  static const ControllerTable t = *design(paper(), {paper().targets[1]}).controllers.front().table;
  return t;
}

}  // namespace ipwalk::bench
