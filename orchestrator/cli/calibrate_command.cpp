// `triax calibrate DB`: the bond strength Γ to simulate a laboratory sample with, from its peak
// state and the study's stored c'(Γ) (docs/model.md#analysis, docs/analysis.md).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/plotting_scripts.h"
#include "orchestrator/fitting/study_analysis.h"
#include "orchestrator/store/results_store.h"

namespace triax::cli {
namespace {

struct LabPeak {
  std::string name;
  std::string density;
  double sigma3_pa = 0.0;  ///< Pa
  double q_pa = 0.0;       ///< q = σ1 − σ3 at the peak, Pa
};

/// CSV with a header naming the columns sample, density, sigma3_pa, q_pa; lines starting with # are comments.
std::vector<LabPeak> read_lab_peaks(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw UsageError(fmt::format("cannot read {}", file.string()));
  std::vector<LabPeak> peaks;
  std::vector<std::string> header;
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> fields;
    std::stringstream stream(line);
    for (std::string field; std::getline(stream, field, ',');) fields.push_back(field);
    if (header.empty()) {
      header = fields;
      for (const char* required : {"sample", "density", "sigma3_pa", "q_pa"})
        if (std::find(header.begin(), header.end(), required) == header.end())
          throw UsageError(fmt::format("{}:{}: the header lacks the column '{}' (needs sample,density,sigma3_pa,q_pa)",
                                       file.string(), line_number, required));
      continue;
    }
    const auto column = [&](const std::string& name) -> std::string {
      const auto at = static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
      if (at >= fields.size())
        throw UsageError(fmt::format("{}:{}: no value for column '{}'", file.string(), line_number, name));
      return fields[at];
    };
    const auto number = [&](const std::string& name) {
      const std::string text = column(name);
      char* end = nullptr;
      const double value = std::strtod(text.c_str(), &end);
      if (text.empty() || *end != '\0')
        throw UsageError(fmt::format("{}:{}: {} = '{}' is not a number (Pa)", file.string(), line_number, name, text));
      return value;
    };
    peaks.push_back({column("sample"), column("density"), number("sigma3_pa"), number("q_pa")});
  }
  return peaks;
}

}  // namespace

namespace {

const CommandLine kCalibrateLine{
    "usage: triax calibrate DB (--density D --sigma3 PA --q PA | --csv FILE) [--study NAME] [--out FILE.csv]\n"
    "  The bond strength Γ reproducing a laboratory peak: c' = q/(2 cos φ) − (2σ3 + q) tan φ / 2 with\n"
    "  the density's φ, then c'(Γ) = c' solved on the chosen correlation stored by `triax fit`.\n"
    "  --csv: columns sample,density,sigma3_pa,q_pa (example: studies/example-lab-peaks.csv).\n"
    "  --out: also write the results as CSV (sample,density,sigma3_pa,q_pa,phi_deg,c_prime_pa,gamma_j_m2,\n"
    "         gamma_standard_error_j_m2,form,extrapolated,remark; empty Γ when none was found).\n",
    {"density", "sigma3", "q", "csv", "study", "out"},
    {},
    1,
    1,
    "expected a database and either --density/--sigma3/--q or --csv"};

}  // namespace

int calibrate_command(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kCalibrateLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const bool single = options.value("density") || options.value("sigma3") || options.value("q");
  if (single == options.value("csv").has_value())
    throw UsageError(kCalibrateLine.wrong_positionals, kCalibrateLine.usage);
  const std::filesystem::path db = options.positionals()[0];
  if (!std::filesystem::exists(db)) throw UsageError(fmt::format("no database {}", db.string()));
  std::vector<LabPeak> peaks;
  if (single) {
    if (!options.value("density") || !options.value("sigma3") || !options.value("q"))
      throw UsageError("a single peak needs --density, --sigma3 (Pa) and --q (Pa)");
    peaks.push_back({"sample", *options.value("density"), options.number("sigma3", 0.0), options.number("q", 0.0)});
  } else {
    peaks = read_lab_peaks(*options.value("csv"));
  }
  const ResultsStore store = ResultsStore::open_read_only(db);
  fmt::print("{:<16} {:<13} {:>10} {:>10} {:>8} {:>11} {:>10} {:>8}  {}\n", "sample", "density", "sigma3_kPa", "q_kPa",
             "phi_deg", "c_prime_kPa", "gamma_J_m2", "+-", "form / remark");
  int failures = 0;
  std::string table =
      "sample,density,sigma3_pa,q_pa,phi_deg,c_prime_pa,gamma_j_m2,gamma_standard_error_j_m2,form,"
      "extrapolated,remark\n";
  for (const LabPeak& peak : peaks) {
    try {
      const fitting::CohesionModel model = fitting::read_cohesion_model(store, peak.density, options.value("study"));
      const double c_prime = fitting::cohesion_of_lab_peak(peak.sigma3_pa, peak.q_pa, model.phi_deg);
      const fitting::Calibration calibration = fitting::invert_correlation(model.cohesion, c_prime);
      table += fmt::format(
          "{},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{},{},{},\n", csv_field(peak.name), csv_field(peak.density),
          peak.sigma3_pa, peak.q_pa, model.phi_deg, c_prime, calibration.gamma,
          std::isfinite(calibration.gamma_standard_error) ? fmt::format("{:.17g}", calibration.gamma_standard_error)
                                                          : "",
          to_string(model.cohesion.form), calibration.extrapolated ? 1 : 0);
      fmt::print("{:<16} {:<13} {:>10.1f} {:>10.1f} {:>8.2f} {:>11.2f} {:>10.3f} {:>8}  {}{}\n", peak.name,
                 peak.density, peak.sigma3_pa / 1e3, peak.q_pa / 1e3, model.phi_deg, c_prime / 1e3, calibration.gamma,
                 std::isfinite(calibration.gamma_standard_error)
                     ? fmt::format("{:.3f}", calibration.gamma_standard_error)
                     : "unknown",
                 to_string(model.cohesion.form), calibration.extrapolated ? ", extrapolated beyond the fitted Γ" : "");
    } catch (const fitting::FitError& e) {
      ++failures;
      table += fmt::format("{},{},{:.17g},{:.17g},,,,,,,{}\n", csv_field(peak.name), csv_field(peak.density),
                           peak.sigma3_pa, peak.q_pa, csv_field(e.what()));
      fmt::print("{:<16} {:<13} {:>10.1f} {:>10.1f}  no Γ: {}\n", peak.name, peak.density, peak.sigma3_pa / 1e3,
                 peak.q_pa / 1e3, e.what());
    }
  }
  if (const auto out = options.value("out")) write_file_atomically(*out, table);
  return failures > 0 ? 1 : 0;
}

}  // namespace triax::cli
