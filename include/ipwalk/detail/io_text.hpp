// Internal: text helpers shared by the readers and writers of io.
#pragma once

#include <string>

namespace ipwalk::detail {

/// The shortest text that reads back as x (0.6, not 0.59999999999999998).
std::string format_double(double x);

/// The whole file at `path`; InputError if it cannot be opened.
std::string read_text(const std::string& path);

}  // namespace ipwalk::detail
