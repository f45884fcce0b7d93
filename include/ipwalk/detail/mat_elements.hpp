// Internal: the structural check of a MATLAB file before matio reads it.
#pragma once

#include <string>

namespace ipwalk::detail {

/// Throws InputError (naming `path`) unless every element of the level-5
/// MAT file `bytes` lies inside the file, every array's dimensions and data
/// agree with its size, inside compressed elements too, every array is of a
/// class ipwalk reads (numeric, logical, char, cell, struct) and laid out as
/// matio assumes, and the file stays within per-file budgets of arrays,
/// slots, values, field-name bytes and inflated bytes (mat_elements.cpp).
/// Level 4 and level 7.3 (HDF5) files are refused.
void check_mat_elements(const std::string& path, const std::string& bytes);

}  // namespace ipwalk::detail
