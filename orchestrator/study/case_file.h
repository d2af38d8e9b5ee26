#pragma once
// Case files: one triaxial test described in TOML (docs/case-file.md), read into a
// CaseDescription and validated in full before anything runs. Every error names the file,
// line:column, the dotted key, the value and what is allowed; all errors are reported at once.
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "engine/protocol/case_description.h"

namespace triax {

/// Problems what() lists, one per line; errors() has them all.
inline constexpr std::size_t kShownErrorLines = 30;

/// A case or study file that cannot be used. what() lists the problems found (the first
/// kShownErrorLines), one per line, each as "file:line:column: key = value: what is wrong and what
/// is allowed".
class CaseFileError : public std::runtime_error {
 public:
  explicit CaseFileError(std::vector<std::string> errors);
  [[nodiscard]] const std::vector<std::string>& errors() const { return errors_; }

 private:
  std::vector<std::string> errors_;
};

/// Reads and validates a case file; throws CaseFileError (also when the file cannot be read).
CaseDescription read_case_file(const std::filesystem::path& path);

/// Parses and validates the text of a case file; `source_name` is the file name used in errors.
/// Besides the checks of apply_case_table, requires density, bond_strength and one of
/// confining_pressure / confining_pressure_kpa; name defaults to the stem of `source_name`.
CaseDescription parse_case_toml(std::string_view text, std::string_view source_name);

/// Applies the keys of `table` (the layout of a case file) over `description`, then validates the
/// result. Keys absent from the table keep their value in `description`, except that setting
/// `density` resets protocol.generation_friction to the density's default unless the same table
/// sets it, and `[fidelity] preset` replaces every knob before the table's explicit knobs apply.
/// `key_prefix` (e.g. "base") is prepended to the dotted keys named in errors. Collects every
/// problem and throws one CaseFileError; `description` is then partly updated and must be dropped.
void apply_case_table(const toml::table& table, CaseDescription& description, std::string_view source_name,
                      std::string_view key_prefix = {});

/// μ of generation and first compression (docs/model.md#protocol, generation): 0.3 loose, 0.1 medium dense.
double default_generation_friction(DensityClass density);

/// The reference paper's samples (docs/preparation.md): e at the start of shear and bonds created, at
/// kPaperParticleCount spheres.
struct PaperTargets {
  double void_ratio;
  std::int64_t bonds;
};
inline constexpr std::int64_t kPaperParticleCount = 5206;
PaperTargets paper_targets(DensityClass density);

/// The knobs a preparation with a target starts from, unless the case sets them (docs/preparation.md).
struct PreparationDefaults {
  double generation_friction;       ///< μ of stages 2–3, dimensionless
  double gas_velocity;              ///< m/s
  double target_void_ratio_offset;  ///< fall of e from the prepared sample to the start of shear
};
PreparationDefaults preparation_defaults(DensityClass density);

/// Fewest spheres a case may have, whatever its PSD (see validate_cell_thickness in case_file.cpp).
inline constexpr std::int64_t kMinimumParticleCount = 50;

/// Memory a run takes per sphere, bytes, for the check against the machine's memory: measured
/// ~1.3 kB (docs/performance.md, 140 562 spheres), doubled for bonded histories and output buffers.
inline constexpr double kBytesPerSphere = 2600.0;

/// Most time steps a stage of a case may take (first_compression_max_steps, equilibration_steps,
/// the shear's final_axial_strain / (shear_strain_rate Δt)): a thousand times the paper's ~1e6,
/// so that a typo is refused at once instead of running for months.
inline constexpr std::int64_t kMaximumStageSteps = 1'000'000'000;

/// Longest case name, bytes: it names files (<name>-<key>.checkpoint.tmp must fit a file system's
/// 255-byte names).
inline constexpr std::size_t kMaximumCaseNameBytes = 200;

/// Why `name` cannot name a case's files: it must be a plain file name (no folder separator, not
/// "." or "..", no control characters) of at most kMaximumCaseNameBytes bytes. Empty when it can.
std::string case_name_problem(std::string_view name);

/// Physical memory of this machine, bytes (0 when unknown).
double machine_memory_bytes();

/// Densest solid fraction assumed for a sample (random close packing of spheres): the validation
/// sizes the smallest cell of a test from it.
inline constexpr double kDensestSolidFraction = 0.64;

/// Smallest edge the periodic cell may have during this case's test, m: twice the interaction
/// range, 2 (largest diameter + bond reach at Γ + neighbour skin) (PeriodicCell::require_thickness).
double minimum_cell_edge(const CaseDescription& description);

/// Cell height, in largest diameters, below which the shear is refused: a column of spheres locks
/// across the cell and q spikes. Measured on 300 spheres of the reference PSD sheared to
/// εa = 0.46 (docs/case-file.md, "Too few spheres"): q rose 2.3–5.6 × its preceding level once the
/// cell was 2.7–2.9 largest diameters tall, and at most 1.6 × while it was taller than 3.2.
inline constexpr double kLockedColumnHeight = 3.0;

/// Smallest height the cell may reach during the shear, m: kLockedColumnHeight largest diameters.
double minimum_cell_height(const CaseDescription& description);

/// Smallest edge the cell reaches during this case's test, m: the cube at kDensestSolidFraction,
/// shortened axially by the whole shear, exp(−final_axial_strain).
double smallest_cell_edge(const CaseDescription& description);

}  // namespace triax
