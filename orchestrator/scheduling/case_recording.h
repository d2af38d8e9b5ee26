#pragma once
// A triaxial test's HDF5 output (docs/output-format.md), shared by `triax run` and the study
// runner: the file opened fresh or continued, and the hooks that write the run into it.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "engine/io/case_output.h"
#include "engine/protocol/triaxial_run.h"

namespace triax {

/// Creates the case's HDF5 file with its parameters (the canonical ones, plus `extra`), or opens
/// it to continue a run (`resuming`).
CaseOutput open_case_output(const std::filesystem::path& path, bool resuming, const CaseDescription& description,
                            const std::vector<std::pair<std::string, std::string>>& extra);

/// Writes what the preparation found (knob values, e and contacts of the prepared sample) as
/// /parameters attributes `preparation.*`.
void record_preparation(CaseOutput& output, const PreparationResult& preparation);

/// Points the run's record, bond-break and snapshot hooks at `output` (keeping none of theirs).
void record_into(CaseOutput& output, const CaseDescription& description, RunOptions& run);

}  // namespace triax
