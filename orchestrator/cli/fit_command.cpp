// `triax fit DB`: the analysis stage (docs/analysis.md) of every study in a results database.
#include <algorithm>
#include <filesystem>

#include <fmt/format.h>

#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/table.h"
#include "orchestrator/fitting/fidelity_trade.h"
#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/store/results_store.h"

namespace triax::cli {

namespace {

const CommandLine kFitLine{
    "usage: triax fit DB [--study NAME] [--quiet]\n"
    "  Fits Mohr–Coulomb envelopes, c' with φ fixed, c'(Γ), critical state lines and λ(Γ), e1(Γ)\n"
    "  over the finished cases of each study in DB and stores them in its fits and correlations\n"
    "  tables (replacing earlier ones). Definitions and queries: docs/analysis.md.\n",
    {"study"},
    {"quiet"},
    1,
    1,
    "expected one results database"};

}  // namespace

int fit_command(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kFitLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path db = options.positionals()[0];
  if (!std::filesystem::exists(db)) throw UsageError(fmt::format("no database {}", db.string()));
  StoreOptions store_options;
  store_options.create_schema = false;  // a file that is not a results database stays as it is
  ResultsStore store = ResultsStore::open(db, store_options);
  std::vector<std::string> studies = fitting::studies_in(store);
  if (options.value("study")) {
    if (std::find(studies.begin(), studies.end(), *options.value("study")) == studies.end())
      throw UsageError(fmt::format("{} has no study '{}'", db.string(), *options.value("study")));
    studies = {*options.value("study")};
  }
  for (const std::string& study : studies) {
    // A study of several fidelity presets (studies/fidelity.toml): the fits of docs/model.md#analysis use
    // its paper-fidelity tests, and every preset enters the speed-against-accuracy trade.
    const std::vector<fitting::TradeCase> trade_cases = fitting::read_trade_cases(store, study);
    const bool trade = fitting::has_fidelity_trade(trade_cases);
    std::vector<fitting::CaseResult> cases;
    if (trade) {
      for (const fitting::TradeCase& c : trade_cases)
        if (c.preset == "paper") cases.push_back(c.result);
    } else {
      cases = fitting::read_case_results(store, study);
    }
    const fitting::StudyAnalysis analysis = fitting::analyse_cases(cases);
    fitting::store_analysis(store, study, analysis);
    const std::vector<fitting::TradeRow> trade_rows =
        trade ? fitting::fidelity_trade(trade_cases) : std::vector<fitting::TradeRow>{};
    store.replace_fits(study, fitting::kFidelityTrade, fitting::trade_fit_records(trade_rows));
    fmt::print(
        "study {}: {} finished cases{}\n", study, trade ? trade_cases.size() : cases.size(),
        trade ? fmt::format(" ({} at paper fidelity fitted; all presets in the fidelity trade)", cases.size()) : "");
    for (const std::string& note : analysis.notes) fmt::print("  note: {}\n", note);
    if (trade) {
      fmt::print(
          "\nfidelity trade (RMS error against paper fidelity on the same seed; yardstick: seed scatter at "
          "paper fidelity; docs/fidelity.md):\n");
      QueryResult table;
      table.columns = {"preset", "spheres", "core_s_per_test", "quantity", "error_rms", "paper_seed_scatter",
                       "matched"};
      for (const fitting::TradeRow& row : trade_rows)
        table.rows.push_back({row.preset, fmt::format("{:.0f}", row.particles),
                              fmt::format("{:.1f}", row.core_seconds_per_case), row.quantity,
                              fmt::format("{:.4g}", row.error_rms), fmt::format("{:.4g}", row.seed_scatter_rms),
                              std::to_string(row.matched)});
      print_table(table, false);
    }
    if (options.flag("quiet")) continue;
    const std::string where = fmt::format("WHERE study = '{}'", study);
    const std::string fits_where = fmt::format("{} AND fit_kind <> '{}'", where, fitting::kFidelityTrade);
    fmt::print("\nfits:\n");
    const auto formatted = [](const char* column, const char* format) {
      return fmt::format("CASE WHEN {0} IS NULL THEN '' ELSE printf('{1}', {0}) END", column, format);
    };
    print_table(
        store.query(fmt::format("SELECT fit_kind, density, bond_strength AS gamma_j_m2, parameter, {} AS value, "
                                "{} AS standard_error, {} AS r_squared, n FROM fits {} "
                                "ORDER BY fit_kind, density, bond_strength, parameter",
                                formatted("value", "%.6g"), formatted("standard_error", "%.3g"),
                                formatted("r_squared", "%.4f"), fits_where)),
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
