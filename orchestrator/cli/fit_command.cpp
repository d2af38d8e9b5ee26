// `triax fit DB`: the analysis stage (docs/analysis.md) of every study in a results database.
#include <algorithm>
#include <filesystem>

#include <fmt/format.h>

#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/table.h"
#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/store/results_store.h"

namespace triax::cli {

int fit_command(const Arguments& args) {
  const OptionReader options(args, {"study"}, {"help", "quiet"});
  if (options.flag("help") || options.positionals().size() != 1) {
    fmt::print("usage: triax fit DB [--study NAME] [--quiet]\n"
               "  Fits Mohr–Coulomb envelopes, c' with φ fixed, c'(Γ), critical state lines and λ(Γ), e1(Γ)\n"
               "  over the finished cases of each study in DB and stores them in its fits and correlations\n"
               "  tables (replacing earlier ones). Definitions and queries: docs/analysis.md.\n");
    if (!options.flag("help")) throw UsageError("expected one results database");
    return 0;
  }
  const std::filesystem::path db = options.positionals()[0];
  if (!std::filesystem::exists(db)) throw UsageError(fmt::format("no database {}", db.string()));
  ResultsStore store = ResultsStore::open(db);
  std::vector<std::string> studies = fitting::studies_in(store);
  if (options.value("study")) {
    if (std::find(studies.begin(), studies.end(), *options.value("study")) == studies.end())
      throw UsageError(fmt::format("{} has no study '{}'", db.string(), *options.value("study")));
    studies = {*options.value("study")};
  }
  for (const std::string& study : studies) {
    const std::vector<fitting::CaseResult> cases = fitting::read_case_results(store, study);
    const fitting::StudyAnalysis analysis = fitting::analyse_cases(cases);
    fitting::store_analysis(store, study, analysis);
    fmt::print("study {}: {} finished cases\n", study, cases.size());
    for (const std::string& note : analysis.notes) fmt::print("  note: {}\n", note);
    if (options.flag("quiet")) continue;
    const std::string where = fmt::format("WHERE study = '{}'", study);
    fmt::print("\nfits:\n");
    const auto formatted = [](const char* column, const char* format) {
      return fmt::format("CASE WHEN {0} IS NULL THEN '' ELSE printf('{1}', {0}) END", column, format);
    };
    print_table(store.query(fmt::format("SELECT fit_kind, density, bond_strength AS gamma_j_m2, parameter, {} AS value, "
                                        "{} AS standard_error, {} AS r_squared, n FROM fits {} "
                                        "ORDER BY fit_kind, density, bond_strength, parameter",
                                        formatted("value", "%.6g"), formatted("standard_error", "%.3g"),
                                        formatted("r_squared", "%.4f"), where)),
                false);
    fmt::print("\ncorrelations (chosen = lowest AICc; third = c of the quadratic):\n");
    print_table(store.query(fmt::format(
                    "SELECT kind, density, form, chosen, {} AS a, {} AS b, {} AS third, {} AS k_or_gamma0, "
                    "{} AS r_squared, {} AS aicc, json_extract(quality_json, '$.n') AS n FROM correlations {} "
                    "ORDER BY kind, density, chosen DESC, form",
                    formatted("json_extract(coefficients_json, '$.a')", "%.5g"),
                    formatted("json_extract(coefficients_json, '$.b')", "%.5g"),
                    formatted("json_extract(coefficients_json, '$.c')", "%.5g"),
                    formatted("coalesce(json_extract(coefficients_json, '$.k'), "
                              "json_extract(coefficients_json, '$.gamma0_j_m2'))",
                              "%.4g"),
                    formatted("json_extract(quality_json, '$.r_squared')", "%.4f"),
                    formatted("json_extract(quality_json, '$.aicc')", "%.2f"), where)),
                false);
  }
  return 0;
}

}  // namespace triax::cli
