// `triax plot DB` and `triax report DB`: the figures of a finished study (PNG and SVG, drawn by
// orchestrator/plotting/study_figures.py from the database) and one self-contained HTML report
// with them, the fits, the correlations and every case's provenance (report.py); `triax plot
// CASE.h5`: one case's shear curves from its HDF5 file (case_curves.py).
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/plotting_scripts.h"
#include "orchestrator/store/results_store.h"

namespace triax::cli {
namespace {

constexpr const char* kFigureOptions =
    "  --study NAME      the study (needed when the database holds several)\n"
    "  --sigma-c KPA     σc of the shear curves drawn by Γ (default: the study's nearest to 300 kPa)\n"
    "  --gamma J_M2      Γ of the shear curves drawn by σc (default: the study's nearest to 20 J/m²)\n"
    "  --lab FILE.csv    laboratory peaks (sample,density,sigma3_pa,q_pa) to calibrate and place on c'(Γ)\n"
    "                    (example: studies/example-lab-peaks.csv)\n";

const std::set<std::string> kFigureValueOptions = {"study", "sigma-c", "gamma", "lab", "out"};

/// Calibrates the laboratory peaks (if asked) and draws the figures into `folder`; returns the
/// arguments that name the study and the calibration for report.py.
std::vector<std::string> draw_figures(const OptionReader& options, const std::filesystem::path& db,
                                      const std::filesystem::path& folder) {
  std::filesystem::create_directories(folder);
  std::vector<std::string> shared;
  if (const auto study = options.value("study")) shared.insert(shared.end(), {"--study", *study});
  std::vector<std::string> arguments = {db.string(), "--out", folder.string(), "--triax", own_executable().string()};
  arguments.insert(arguments.end(), shared.begin(), shared.end());
  if (options.value("sigma-c")) {
    const double sigma_c_kpa = options.number("sigma-c", 0.0);
    if (!(sigma_c_kpa > 0.0))
      throw UsageError(fmt::format("--sigma-c = {}: must be > 0 (kPa)", *options.value("sigma-c")));
    arguments.insert(arguments.end(), {"--sigma-c", fmt::format("{:.17g}", sigma_c_kpa * 1e3)});
  }
  if (options.value("gamma")) {
    const double gamma = options.number("gamma", 0.0);
    if (!(gamma >= 0.0)) throw UsageError(fmt::format("--gamma = {}: must be >= 0 (J/m²)", *options.value("gamma")));
    arguments.insert(arguments.end(), {"--gamma", fmt::format("{:.17g}", gamma)});
  }
  if (const auto lab = options.value("lab")) {
    const std::filesystem::path calibration = folder / "lab-calibration.csv";
    std::vector<std::string> calibrate = {db.string(), "--csv", *lab, "--out", calibration.string()};
    calibrate.insert(calibrate.end(), shared.begin(), shared.end());
    fmt::print("calibration of {}:\n", *lab);
    (void)calibrate_command(calibrate);  // samples without a Γ are listed with the reason, and drawn without
    arguments.insert(arguments.end(), {"--lab-calibration", calibration.string()});
    shared.insert(shared.end(), {"--lab-calibration", calibration.string()});
  }
  run_plotting_script("study_figures.py", arguments, folder.string());
  return shared;
}

std::filesystem::path beside(const std::filesystem::path& db, const std::string& suffix) {
  return db.parent_path() / (db.stem().string() + suffix);
}

/// Whether `path` starts with the HDF5 signature (a case file, not a results database).
bool is_hdf5_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char signature[8] = {};
  in.read(signature, sizeof signature);
  return in && std::string_view(signature, sizeof signature) == std::string_view("\x89HDF\r\n\x1a\n", 8);
}

/// `triax plot CASE.h5`: one case's shear curves from its HDF5 file (case_curves.py, which draws
/// them with the study figures' shear panels).
int plot_case(const OptionReader& options, const std::filesystem::path& case_file) {
  for (const char* study_option : {"study", "sigma-c", "gamma", "lab"})
    if (options.value(study_option))
      throw UsageError(fmt::format("--{} is an option of a study's figures; {} is one case's file", study_option,
                                   case_file.string()));
  std::filesystem::path png =
      options.value("out") ? std::filesystem::path(*options.value("out")) : beside(case_file, "-curves.png");
  if (png.extension() != ".png")
    throw UsageError(
        fmt::format("--out {}: the figure of a case is a .png (an .svg is written beside it)", png.string()));
  if (!png.parent_path().empty()) std::filesystem::create_directories(png.parent_path());
  run_plotting_script("case_curves.py", {case_file.string(), "--out", png.string()}, png.string());
  return 0;
}

std::filesystem::path existing_database(const OptionReader& options) {
  const std::filesystem::path db = options.positionals()[0];
  if (!std::filesystem::exists(db)) throw UsageError(fmt::format("no database {}", db.string()));
  ResultsStore::open_read_only(db).verify();  // a damaged file is refused before any folder is made
  return db;
}

}  // namespace

int plot_command(const Arguments& args) {
  static const CommandLine line{
      fmt::format("usage: triax plot DB [--out DIR] [--study NAME] [--sigma-c KPA] [--gamma J_M2] [--lab FILE.csv]\n"
                  "       triax plot CASE.h5 [--out FIGURE.png]\n"
                  "  Draws the study's figures as PNG and SVG into DIR (default: DB's name + '-figures' beside it):\n"
                  "  shear curves by Γ and by σc per density, Mohr–Coulomb envelopes, c'(Γ) with the calibrated\n"
                  "  laboratory points, critical state lines, λ(Γ) and e1(Γ), the contact law. Run `triax fit DB`\n"
                  "  first for the fitted lines. DIR/figures.json lists them with captions.\n"
                  "  Given one case's HDF5 file, draws its shear curves (q, q/p′, εv, e, intact bonds, contacts\n"
                  "  against εa in %) into FIGURE.png and .svg (default: CASE's name + '-curves.png' beside it).\n{}",
                  kFigureOptions),
      kFigureValueOptions,
      {},
      1,
      1,
      "expected one results database or one case's HDF5 file"};
  const std::optional<OptionReader> read = read_command_line(args, line);
  if (!read) return 0;
  const OptionReader& options = *read;
  if (const std::filesystem::path given = options.positionals()[0]; is_hdf5_file(given))
    return plot_case(options, given);
  const std::filesystem::path db = existing_database(options);
  const std::filesystem::path folder =
      options.value("out") ? std::filesystem::path(*options.value("out")) : beside(db, "-figures");
  (void)draw_figures(options, db, folder);
  return 0;
}

int report_command(const Arguments& args) {
  static const CommandLine line{
      fmt::format(
          "usage: triax report DB [--out FILE.html] [--study NAME] [--sigma-c KPA] [--gamma J_M2] [--lab FILE.csv]\n"
          "  Writes one self-contained HTML file (default: DB's name + '-report.html' beside it): the figures\n"
          "  of `triax plot` embedded, the tables of fits and correlations, the laboratory calibration, and\n"
          "  every case's parameters, results and provenance. The figures are also kept as PNG and SVG in\n"
          "  the report's name + '-figures'.\n{}",
          kFigureOptions),
      kFigureValueOptions,
      {},
      1,
      1,
      "expected one results database"};
  const std::optional<OptionReader> read = read_command_line(args, line);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path db = existing_database(options);
  const std::filesystem::path html =
      options.value("out") ? std::filesystem::path(*options.value("out")) : beside(db, "-report.html");
  const std::filesystem::path folder = beside(html, "-figures");
  std::vector<std::string> arguments = {db.string(), "--figures", folder.string(), "--out", html.string()};
  const std::vector<std::string> shared = draw_figures(options, db, folder);
  arguments.insert(arguments.end(), shared.begin(), shared.end());
  run_plotting_script("report.py", arguments, html.string());
  return 0;
}

}  // namespace triax::cli
