#pragma once
// What the results database keeps of one finished triaxial test (docs/database.md): the case's
// parameters with their provenance, its summary, and a down-sampled copy of its shear curve. Plain
// rows, filled from the engine's types by the helpers below.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "engine/protocol/case_description.h"
#include "engine/protocol/stage_loop.h"
#include "engine/protocol/triaxial_run.h"

namespace triax {

/// A row of `case_warnings`: what a case raised in its run, or the analysis' verdict on it.
struct CaseWarningRecord {
  std::string key;           ///< the node's key (a case, or the preparation it started from)
  std::string stage;         ///< the stage it came from ("shear", ...); '' for the analysis
  std::string affects;       ///< "peak", "critical_state", "shear" or "preparation"
  std::string rule;          ///< short name of the check, e.g. "quasi_static", "not_stationary"
  bool invalidates = false;  ///< the quantities of `affects` are not used
  std::string message;
};

/// A row of `cases`: the parameters a query selects cases by, and where the numbers came from.
struct CaseRecord {
  std::string density;                 ///< "loose" or "medium_dense"
  double confining_pressure_pa = 0.0;  ///< σc, Pa
  double bond_strength_j_m2 = 0.0;     ///< Γ, J/m²
  std::uint64_t seed = 0;              ///< generation RNG seed (at most 2^63 − 1: SQLite integers are signed)
  std::int64_t particle_count = 0;     ///< spheres in the cell
  std::string fidelity;                ///< name of the fidelity preset
  double shear_strain_rate = 0.0;      ///< axial true strain rate of the shear, 1/s
  std::string code_version;            ///< triax version that computed it
  std::string build_type;              ///< CMake build type of that triax (Release, Debug, ...)
  std::string host;                    ///< machine it ran on
  std::string started_at;              ///< ISO-8601 UTC; '' = the node's claim time
  std::string finished_at;             ///< ISO-8601 UTC; '' = the time of the completion
};

/// A row of `case_summaries` (docs/model.md#analysis).
struct SummaryRecord {
  double void_ratio_start_of_shear = 0.0;
  std::int64_t bonds_created = 0;             ///< bonds made at 80 kPa (stage 4)
  std::int64_t bonds_broken = 0;              ///< over the whole test
  std::int64_t bonds_broken_before_peak = 0;  ///< during the shear, from its start to the peak
  std::int64_t bonds_broken_after_peak = 0;   ///< during the shear, from the peak to its end
  double peak_q_pa = 0.0;                     ///< max q over the shear, Pa
  double peak_sigma1_pa = 0.0;                ///< σ1 = σ3 + q at the peak, Pa
  double peak_sigma3_pa = 0.0;                ///< σ3 = (σx + σy)/2 at the peak, Pa
  double peak_p_pa = 0.0;                     ///< p' at the peak, Pa
  double peak_axial_strain = 0.0;             ///< εa at the peak (true strain)
  double critical_p_pa = 0.0;                 ///< p' averaged over the last 10% of strain, Pa
  double critical_q_pa = 0.0;                 ///< q, same window, Pa
  double critical_void_ratio = 0.0;           ///< e, same window
  double critical_q_slope_pa = 0.0;           ///< dq/dεa over the window, Pa
  double critical_e_slope = 0.0;              ///< de/dεa over the window
  std::int64_t total_steps = 0;               ///< time steps of all stages
  std::vector<double> stage_seconds;          ///< wall time per stage, s (index = StageId − 1)
  PreparationResult preparation;              ///< the knobs and the state of its prepared sample
};

/// The case's parameters, with this build's version and this host as provenance.
CaseRecord make_case_record(const CaseDescription& description);

/// The summary row of a test. `rows` is its time series (the shear rows are used): the bonds broken
/// after the peak and σ3 at the peak are read there; the rest comes from `summary`.
SummaryRecord make_summary_record(const CaseSummary& summary, std::span<const SeriesRow> rows);

/// A node's parameters_json: {"canonical": the canonical text, "parameters": every key of it as a
/// JSON value (numbers as numbers, the PSD as psd_diameter and psd_count arrays), "units": the SI
/// unit of each dimensioned one}, so that json_extract reads any parameter (docs/database.md).
std::string node_parameters_json(const std::string& canonical_text);

/// A warning the run of node `key` raised (StageHooks::warning, "stage: text"), as a case_warnings
/// row: its stage, what it affects (the shear, or the preparation) and its rule ("quasi_static",
/// "stage_budget", else "run_warning"). A run's warnings never invalidate its numbers by themselves.
CaseWarningRecord run_warning_record(const std::string& key, const std::string& message);

/// At most `max_rows` (≥ 3) rows of the shear stage of `rows` (rows of other stages are ignored),
/// spread uniformly in axial strain, always keeping the first row, the peak row (max q, the first
/// one on a tie) and the last row. Rows come out in their order; the shear's axial strain only
/// grows, so that order is also the strain's. Throws std::invalid_argument when max_rows < 3.
std::vector<SeriesRow> downsample_shear_curve(std::span<const SeriesRow> rows, std::size_t max_rows = 200);

}  // namespace triax
