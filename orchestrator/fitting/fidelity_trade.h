#pragma once
// The speed-against-accuracy trade of a study that runs the same tests at several fidelity
// presets and seeds (studies/fidelity.toml, docs/model.md#speed-and-accuracy, docs/fidelity.md): per preset, the cost
// of a test and the error of its results against paper fidelity on the same seed, beside the
// seed-to-seed scatter at paper fidelity, the yardstick.
#include <map>
#include <string>
#include <vector>

#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/store/results_store.h"

namespace triax::fitting {

/// A finished case with what the trade compares it by.
struct TradeCase {
  CaseResult result;
  /// Fidelity preset name; where a study runs the paper preset with one of its knobs at several
  /// values, the cases away from the most accurate value are its variants (name_paper_variants).
  std::string preset;
  std::int64_t seed = 0;
  std::int64_t particles = 0;
  double shear_time_step_factor = 0.0;  ///< c of the shear, dimensionless
  double shear_strain_rate = 0.0;       ///< axial true strain rate of the shear, 1/s
  double peak_q_pa = 0.0;               ///< NaN when NULL
  double peak_axial_strain = 0.0;
  double core_seconds = 0.0;  ///< its own wall time plus its share of its preparation's, s
  /// The bond breakage curve of a cemented test: (εa, intact bonds / bonds created) along the
  /// shear, in strain order; empty for an uncemented one.
  std::vector<std::pair<double, double>> intact_bonds;
};

std::vector<TradeCase> read_trade_cases(const ResultsStore& store, const std::string& study);

/// Among the paper preset's cases, the most accurate value of each knob a study varies (the
/// smallest shear c, the slowest shear, the most spheres) is the reference, "paper"; a case with
/// any other value is a variant named by what differs, e.g. "paper, shear c = 0.3",
/// "paper, strain rate 0.0005/s", "paper, 2000 spheres" (docs/fidelity.md).
void name_paper_variants(std::vector<TradeCase>& cases);

/// The quantities compared, with their units: "peak_q_relative" (dimensionless), "peak_axial_strain",
/// "critical_void_ratio", "phi_deg" (degrees), "c_prime_pa" (Pa), "lambda", and
/// "intact_bonds_fraction": the bond breakage curve, the RMS over the shear (kBondCurveStrains) of
/// the difference in the fraction of the created bonds still intact (cemented tests).
struct TradeRow {
  std::string preset;
  std::string quantity;
  double error_rms = 0.0;  ///< RMS over the matched tests (same density, σc, Γ, seed) of preset − paper; NaN if none
  std::int64_t matched = 0;  ///< matched values behind error_rms
  double seed_scatter_rms =
      0.0;  ///< RMS over the cells of the sample standard deviation over seeds at paper fidelity; NaN if < 2 seeds
  double core_seconds_per_case = 0.0;
  double particles = 0.0;  ///< mean spheres per test of the preset
};

/// True when `cases` hold paper fidelity and at least one other preset.
bool has_fidelity_trade(const std::vector<TradeCase>& cases);

/// The trade table (one row per preset and quantity, paper's rows carrying the scatter only).
std::vector<TradeRow> fidelity_trade(const std::vector<TradeCase>& cases);

/// As `fits` rows of kind "fidelity_trade" (docs/fidelity.md): density "pooled", parameter the
/// quantity, value the RMS error, n the matched count, details_json the preset, the scatter and the cost.
std::vector<FitRecord> trade_fit_records(const std::vector<TradeRow>& rows);

inline constexpr const char* kFidelityTrade = "fidelity_trade";

/// Where the bond breakage curves are compared: εa = 0.01, 0.02, … 0.45, those both curves reach.
inline constexpr double kBondCurveStrainStep = 0.01;
inline constexpr int kBondCurveStrains = 45;

}  // namespace triax::fitting
