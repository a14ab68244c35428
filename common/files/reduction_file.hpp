// The /reduction group of a policy file (SPEC §12; layout in docs/policy-format.md).
//
// write_reduction_group writes a ReductionRecord under /reduction; read_reduction_group
// reads it back and validates it on its own: every dataset present, shapes consistent
// with each other and with the grid model of the file (r = reduced dimension, m inputs,
// q outputs, L layers), P of full column rank with P⁺ its pseudo-inverse, D_r symmetric
// positive definite with CᵀC ⪯ D_r, ε_r ≥ 0, δ_r and the grid δ in [0, 1]. A failure is
// an Error naming the file, the dataset, what it holds and what is expected.
#pragma once

#include <string>

#include "common/files/hdf5_io.hpp"
#include "common/reduction/reduction.hpp"

namespace mlsr {

void write_reduction_group(Hdf5Writer& writer, const ReductionRecord& record);
ReductionRecord read_reduction_group(const Hdf5Reader& reader, const std::string& path, Eigen::Index reduced_dim,
                                     Eigen::Index input_dim, Eigen::Index output_dim, Eigen::Index layers);

}  // namespace mlsr
