// `triax plot` and `triax report` as real processes on a small finished study (8 tests of 160
// spheres at two fidelity presets): the figures and the report are checked by tests/orchestrator/cli/check_report.py,
// which decodes every PNG, parses every SVG and the HTML, and matches the embedded figures.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace triax {
namespace {

namespace fs = std::filesystem;

const char* kStudy = R"(name = "small"
[base]
seed = 5
[base.fidelity]
particle_count = 160
final_axial_strain = 0.08
first_compression_min_steps = 1000
first_compression_max_steps = 400000
equilibration_steps = 500
[base.protocol]
shear_record_strain = 0.0008
[matrix]
density = ["loose", "medium_dense"]
confining_pressure_kpa = [100, 300]
bond_strength = [0, 30]
"fidelity.preset" = ["paper", "draft"]
[analysis]
outputs = ["peak", "critical_state"]
)";

struct Outcome {
  int status;
  std::string output;
};

/// Runs `command` through the shell with its output captured.
Outcome run(const std::string& command, const fs::path& log) {
  const int raw = std::system((command + " > '" + log.string() + "' 2>&1").c_str());
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, text.str()};
}

class PlotAndReport : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    folder_ = fs::temp_directory_path() / ("triax-plot-test-" + std::to_string(::getpid()));
    fs::remove_all(folder_);
    fs::create_directories(folder_);
    std::ofstream(folder_ / "small.toml") << kStudy;
    const std::string triax = TRIAX_EXECUTABLE;
    const Outcome study = run(triax + " study run '" + (folder_ / "small.toml").string() + "' --results '" +
                                  folder_.string() + "' --threads 2",
                              folder_ / "study.log");
    ASSERT_EQ(study.status, 0) << study.output;
    const Outcome fit = run(triax + " fit '" + database().string() + "' --quiet", folder_ / "fit.log");
    ASSERT_EQ(fit.status, 0) << fit.output;
  }
  static void TearDownTestSuite() { fs::remove_all(folder_); }
  static fs::path database() { return folder_ / "small.sqlite"; }
  static std::string checker() {
    return "/usr/bin/python3 '" TRIAX_SOURCE_DIR "/tests/orchestrator/cli/check_report.py'";
  }

  static inline fs::path folder_;
};

TEST_F(PlotAndReport, PlotDrawsEveryFigureAsDecodablePngAndSvg) {
  const fs::path figures = folder_ / "figures";
  const Outcome plot = run(std::string(TRIAX_EXECUTABLE) + " plot '" + database().string() + "' --out '" +
                               figures.string() + "' --lab '" TRIAX_SOURCE_DIR "/studies/example-lab-peaks.csv'",
                           folder_ / "plot.log");
  ASSERT_EQ(plot.status, 0) << plot.output;
  EXPECT_EQ(plot.output.find("not drawn"), std::string::npos) << plot.output;
  // 2 densities × (by Γ, by σc) shear figures, 2 envelopes, c'(Γ), CSLs, λ/e1, contact law, fidelity trade.
  const Outcome check = run(checker() + " '" + figures.string() + "' --expect=11", folder_ / "check-plot.log");
  EXPECT_EQ(check.status, 0) << check.output;
  EXPECT_TRUE(fs::exists(figures / "lab-calibration.csv"));
}

TEST_F(PlotAndReport, ReportIsOneHtmlFileEmbeddingEveryFigure) {
  const fs::path html = folder_ / "small-report.html";
  const Outcome report =
      run(std::string(TRIAX_EXECUTABLE) + " report '" + database().string() + "'", folder_ / "report.log");
  ASSERT_EQ(report.status, 0) << report.output;
  ASSERT_TRUE(fs::exists(html)) << report.output;
  const Outcome check =
      run(checker() + " '" + (folder_ / "small-report-figures").string() + "' '" + html.string() + "' --expect=11",
          folder_ / "check-report.log");
  EXPECT_EQ(check.status, 0) << check.output;
  std::ifstream in(html);
  std::stringstream text;
  text << in.rdbuf();
  for (const char* expected : {"Mohr–Coulomb envelopes per density", "Critical state lines", "provenance",
                               "Speed against accuracy", "loose-p300-G30", "triax-model"})
    EXPECT_NE(text.str().find(expected), std::string::npos) << expected;
}

TEST_F(PlotAndReport, BadInputsGetAClearMessage) {
  const std::string triax = TRIAX_EXECUTABLE;
  const Outcome missing = run(triax + " plot '" + (folder_ / "none.sqlite").string() + "'", folder_ / "bad1.log");
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.output.find("no database"), std::string::npos) << missing.output;
  const Outcome study = run(triax + " report '" + database().string() + "' --study nosuch", folder_ / "bad2.log");
  EXPECT_NE(study.status, 0);
  EXPECT_NE(study.output.find("no study 'nosuch'"), std::string::npos) << study.output;
  const Outcome pressure = run(triax + " plot '" + database().string() + "' --sigma-c -5", folder_ / "bad3.log");
  EXPECT_NE(pressure.status, 0);
  EXPECT_NE(pressure.output.find("--sigma-c"), std::string::npos) << pressure.output;
  // A σc the study does not have (it has 100 and 300 kPa) is refused, not replaced by the nearest.
  const Outcome unknown = run(triax + " plot '" + database().string() + "' --sigma-c 200", folder_ / "bad4.log");
  EXPECT_NE(unknown.status, 0);
  EXPECT_NE(unknown.output.find("no finished case at that confining pressure (it has 100, 300 kPa)"), std::string::npos)
      << unknown.output;
}

}  // namespace
}  // namespace triax
