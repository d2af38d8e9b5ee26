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

/// A case or study file that cannot be used. what() lists every problem found, one per line, each
/// as "file:line:column: key = value: what is wrong and what is allowed".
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

/// Densest solid fraction assumed for a sample (random close packing of spheres): the validation
/// sizes the smallest cell of a test from it.
inline constexpr double kDensestSolidFraction = 0.64;

/// Smallest edge the periodic cell may have during this case's test, m: twice the interaction
/// range, 2 (largest diameter + bond reach at Γ + neighbour skin) (PeriodicCell::require_thickness).
double minimum_cell_edge(const CaseDescription& description);

/// Smallest edge the cell reaches during this case's test, m: the cube at kDensestSolidFraction,
/// shortened axially by the whole shear, exp(−final_axial_strain).
double smallest_cell_edge(const CaseDescription& description);

}  // namespace triax
