#pragma once
// A triaxial test's HDF5 output (docs/output-format.md), shared by `triax run` and the study
// runner: the file opened fresh or continued, and the hooks that write the run into it.
#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "engine/io/case_output.h"
#include "engine/protocol/triaxial_run.h"

namespace triax {

/// The environment variable naming the person responsible for the case files (/h5md/author).
inline constexpr const char* kAuthorVariable = "TRIAX_AUTHOR";
inline constexpr std::size_t kAuthorMaxBytes = 200;

/// The author of the case files: $TRIAX_AUTHOR, or "unknown" when it is unset. Throws
/// std::invalid_argument naming the variable when it is blank, holds control characters or is
/// longer than kAuthorMaxBytes.
std::string case_author();

/// Creates the case's HDF5 file with its parameters (the canonical ones, plus `extra`), or opens
/// it to continue a run (`resuming`).
CaseOutput open_case_output(const std::filesystem::path& path, bool resuming, const CaseDescription& description,
                            const std::vector<std::pair<std::string, std::string>>& extra);

/// The case's HDF5 file continued from its checkpoint when both are there and usable; otherwise a
/// new file, the checkpoint removed. A full disk or a crash can leave either damaged: a checkpoint
/// that fails its checks (magic, size, CRC) or an HDF5 file that cannot be opened to append makes
/// the case start again from its preparation, and `say` is told why, instead of the case failing
/// on every run. A checkpoint's temporary file, left by a kill, is removed. `continuing` says which.
CaseOutput open_case_output_to_continue(const std::filesystem::path& path, const std::filesystem::path& checkpoint,
                                        const CaseDescription& description,
                                        const std::vector<std::pair<std::string, std::string>>& extra,
                                        const std::function<void(const std::string& why)>& say, bool& continuing);

/// Why a checkpoint (or prepared sample) cannot be read back: damaged, truncated, unreadable.
/// Empty when it can.
std::string checkpoint_damage(const std::filesystem::path& checkpoint);

/// Writes what the preparation found (knob values, e and contacts of the prepared sample) as
/// /parameters attributes `preparation.*`.
void record_preparation(CaseOutput& output, const PreparationResult& preparation);

/// Points the run's record, bond-break and snapshot hooks at `output` (keeping none of theirs).
void record_into(CaseOutput& output, const CaseDescription& description, RunOptions& run);

}  // namespace triax
