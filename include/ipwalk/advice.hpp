// Advice for a user's mistakes: the nearest valid name to a misspelt one, and
// warnings about values that are valid but unlikely for a walker (a unit
// mistake, a full range given for a half-width). Data in, data out: the CLI
// prints them.
#pragma once
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "ipwalk/model.hpp"

namespace ipwalk {

/// Levenshtein distance (for short names: keys, options).
std::size_t edit_distance(const std::string& a, const std::string& b);

/// The candidate nearest to `word`, if at most `max_distance` edits away (the
/// first of equally near ones).
std::optional<std::string> nearest(const std::string& word, const std::vector<std::string>& candidates,
                                   std::size_t max_distance);

/// One warning per implausible value of a valid config: "key 'walker.mass' =
/// 30000 kg ...: grams?". Empty for a plausible walker.
std::vector<std::string> implausible_values(const Config& config);

}  // namespace ipwalk
