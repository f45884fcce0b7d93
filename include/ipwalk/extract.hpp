// Extraction of a controller table from the design engine's level sets.
//
// Every measured piece has a set of commands that serve its window (per grid
// step angle, an interval of push-offs). A table holds few nodes, so the
// extraction keeps one command for as long a run of pieces as it can (greedy
// longest run: the fewest changes for a piecewise-constant command), changes
// command between runs over a short blend (two close nodes: the near-jumps a
// good controller needs), then removes every node whose neighbours' linear
// blend still serves each piece in between.
#pragma once

#include <optional>
#include <vector>

#include "ipwalk/synthesis.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk {

struct ExtractOptions {
  double blend_width = 0.0;  ///< measured-speed width of a change of command (0: a quarter piece)
  int max_nodes = 100;       ///< the table is refused (nullopt) beyond this
  /// A true speed the certified goal set is sure to hold (the target). The
  /// pieces measured at it + dw and - dw take the low and the high end of
  /// their push-offs, and so do the pieces whose windows start just above
  /// the first ring's floor (end just below its ceiling), which that speed
  /// reaches: from inside the goal set the worst case then reaches the goal's
  /// edges, and the certified goal set is the goal the levels were built for.
  std::optional<double> attain_from;
  /// Bounds on the table's slopes: each change of command then ramps over
  /// at least |change| / limit of measured speed (and attain_from's held
  /// pieces are not held: their one-piece runs leave no room for a ramp).
  SlopeLimits slopes;
};

struct ExtractedTable {
  ControllerTable table;
  int runs = 0;           ///< constant-command runs before node removal
  int unserved = 0;       ///< pieces no single command could serve (the table still covers them)
  int rough_blends = 0;   ///< changes of command whose blend the engine could not confirm
  /// The table keeps ExtractOptions::slopes (false: a ramp wider than the
  /// speed range, runs shorter than the ramps around them, a ramp past an end
  /// of the range, or slopes over the limits: the table is only the closest).
  bool slopes_kept = true;
};

/// The table for the given level sets, or nullopt if it needs more than
/// options.max_nodes nodes.
std::optional<ExtractedTable> extract_table(const Synthesis& synthesis, const LevelSets& levels,
                                            const ExtractOptions& options = {});

}  // namespace ipwalk
