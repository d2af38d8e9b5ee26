#pragma once
// The analysis stage of a study (docs/analysis.md): reads the finished cases of a study from its
// results database, runs the fits of fits.h over them, and turns the results into `fits` and
// `correlations` rows. `triax fit` stores them, `triax calibrate` reads the c'(Γ) back.
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "orchestrator/fitting/case_validity.h"
#include "orchestrator/fitting/fits.h"
#include "orchestrator/store/results_store.h"

namespace triax::fitting {

/// What the analysis needs of one finished case (cases ⨝ case_summaries), with the validity
/// rules applied (case_validity.h): a peak or critical state they refuse is NaN here, and
/// `warnings` says why.
struct CaseResult {
  std::string label;                   ///< nodes.label, for messages
  std::string density;                 ///< "loose" or "medium_dense"
  double bond_strength_j_m2 = 0.0;     ///< Γ, J/m²
  double confining_pressure_pa = 0.0;  ///< σc, Pa
  double peak_sigma1_pa = 0.0;         ///< Pa (NaN when NULL)
  double peak_sigma3_pa = 0.0;         ///< Pa (NaN when NULL)
  double critical_p_pa = 0.0;          ///< Pa (NaN when NULL)
  double critical_void_ratio = 0.0;    ///< NaN when NULL
  std::string key{};                   ///< the case's key ('' for cases made in memory)
  /// The values of the study's other varying parameters ("shear_friction=0.1"); '' when nothing
  /// but density, Γ and σc varies. Fits never pool cases of different groups.
  std::string group{};
  std::vector<CaseWarning> warnings{};  ///< the validity rules' verdicts
};

/// The studies of the database, by name.
std::vector<std::string> studies_in(const ResultsStore& store);
/// The finished cases of `study` (through study_nodes).
std::vector<CaseResult> read_case_results(const ResultsStore& store, const std::string& study);

/// The fit kinds and correlation kinds the analysis writes.
inline constexpr const char* kMohrCoulomb = "mohr_coulomb";
inline constexpr const char* kMohrCoulombFixedPhi = "mohr_coulomb_fixed_phi";
inline constexpr const char* kCriticalStateLine = "critical_state_line";
inline constexpr const char* kCohesionOfGamma = "c_prime_vs_gamma";
inline constexpr const char* kLambdaOfGamma = "lambda_vs_gamma";
inline constexpr const char* kE1OfGamma = "e1_vs_gamma";

struct StudyAnalysis {
  std::map<std::string, std::vector<FitRecord>> fits;                  ///< by fit kind (every kind present)
  std::map<std::string, std::vector<CorrelationRecord>> correlations;  ///< by kind (every kind present)
  std::vector<std::string> notes;                ///< for people: what was skipped or is exact, and why
  std::vector<CaseWarningRecord> case_warnings;  ///< the verdicts on the cases (case_warnings rows)
};

/// Every fit of docs/model.md#analysis over `cases`, per group of cases that differ only in σc (and
/// density, Γ across the fits over them): every record's details_json names its group when the
/// study has more than one. Never throws for degenerate groups: it leaves them out and says why
/// in `notes`.
StudyAnalysis analyse_cases(const std::vector<CaseResult>& cases);

/// Replaces the study's rows of every kind of `analysis` (kinds with no row are emptied) and its
/// analysis verdicts in case_warnings, so that running the analysis twice gives the same rows.
void store_analysis(ResultsStore& store, const std::string& study, const StudyAnalysis& analysis);

/// A c'(Γ) (or any correlation) rebuilt from its stored row.
CorrelationFit correlation_from_record(const std::string& form, const std::string& coefficients_json,
                                       const std::string& quality_json);

/// The stored chosen c'(Γ) of `density` and that density's φ, for calibration.
struct CohesionModel {
  std::string study;
  std::string density;
  double phi_deg = 0.0;  ///< the density's average φ, degrees
  CorrelationFit cohesion;
};
/// Throws FitError when the database holds no chosen c'(Γ) for the density (run `triax fit`).
CohesionModel read_cohesion_model(const ResultsStore& store, const std::string& density,
                                  const std::optional<std::string>& study = std::nullopt);

/// `text` as an SQL string literal ('it''s').
std::string quoted_sql(const std::string& text);
/// A query result's field as a number, NaN when it is NULL (empty).
double number_or_nan(const std::string& text);

/// The number of a flat JSON object's key ("key": 1.5), NaN when absent or null.
double json_number(const std::string& json, const std::string& key);

}  // namespace triax::fitting
