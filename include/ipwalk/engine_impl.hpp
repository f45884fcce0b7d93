// Template implementation of compute_transitions (included by engine.hpp).
#pragma once

#include <vector>

#include "ipwalk/detail/parallel.hpp"

namespace ipwalk {

template <SetModel M>
TransitionTable compute_transitions(const M& model, int threads) {
  const CellGrid& grid = model.grid();
  TransitionTable table(grid, model.control_count());
  detail::parallel_for(static_cast<std::size_t>(grid.size()), threads, [&](std::size_t cell) {
    const int c = static_cast<int>(cell);
    std::vector<CellTransition> row(static_cast<std::size_t>(model.control_count()));
    model.transitions(c, row);
    for (int u = 0; u < model.control_count(); ++u) table.set(c, u, row[static_cast<std::size_t>(u)]);
  });
  return table;
}

}  // namespace ipwalk
