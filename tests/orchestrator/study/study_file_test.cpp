// Study files: the reference study expands to the 40 cases of docs/model.md#reference-study in file order, presets
// can be an axis under explicit knobs, and every malformed study is refused with its key, value
// and line before anything runs.
#include "orchestrator/study/study_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "engine/protocol/fidelity_presets.h"
#include "orchestrator/study/case_file.h"

namespace triax {
namespace {

const std::filesystem::path kStudies = std::filesystem::path(TRIAX_SOURCE_DIR) / "studies";

/// The error text of parsing `text` as "study.toml" (empty when it parses).
std::string error_of(const std::string& text) {
  try {
    parse_study_toml(text, "study.toml");
  } catch (const CaseFileError& error) {
    return error.what();
  }
  return {};
}

std::vector<std::string> names_of(const StudyDefinition& study) {
  std::vector<std::string> names;
  for (const StudyCase& study_case : study.cases) names.push_back(study_case.name);
  return names;
}

TEST(StudyFile, PaperStudyIsTheReferenceMatrixInFileOrder) {
  const StudyDefinition study = read_study_file(kStudies / "paper.toml");
  EXPECT_EQ(study.name, "paper");
  EXPECT_FALSE(study.description.empty());
  EXPECT_NE(study.source_text.find("[matrix]"), std::string::npos);
  ASSERT_EQ(study.cases.size(), 40u);  // docs/model.md#reference-study: 2 × 4 × 5
  ASSERT_EQ(study.axes.size(), 3u);
  EXPECT_EQ(study.axes[0].key, "density");  // file order, not the alphabetical order of a TOML table
  EXPECT_EQ(study.axes[1].key, "confining_pressure_kpa");
  EXPECT_EQ(study.axes[2].key, "bond_strength");

  // The first axis varies slowest.
  EXPECT_EQ(study.cases[0].name, "loose-p100-G0");
  EXPECT_EQ(study.cases[1].name, "loose-p100-G10");
  EXPECT_EQ(study.cases[5].name, "loose-p300-G0");
  EXPECT_EQ(study.cases[20].name, "medium_dense-p100-G0");
  EXPECT_EQ(study.cases[39].name, "medium_dense-p1000-G40");

  const std::vector<double> pressures{100e3, 300e3, 500e3, 1000e3};  // Pa
  const std::vector<double> bond_strengths{0, 10, 20, 30, 40};       // J/m²
  for (std::size_t c = 0; c < study.cases.size(); ++c) {
    const CaseDescription& d = study.cases[c].description;
    SCOPED_TRACE(study.cases[c].name);
    EXPECT_EQ(d.name, study.cases[c].name);
    EXPECT_EQ(d.density, c < 20 ? DensityClass::loose : DensityClass::medium_dense);
    EXPECT_EQ(d.confining_pressure, pressures[c / 5 % 4]);
    EXPECT_EQ(d.bond_strength, bond_strengths[c % 5]);
    // docs/preparation.md: the paper's targets, and the targeted knobs of the density
    EXPECT_EQ(d.generation_friction, c < 20 ? 0.22 : 0.1);
    EXPECT_EQ(d.gas_velocity, c < 20 ? 1e-6 : 0.0);
    EXPECT_EQ(d.target_void_ratio, c < 20 ? 0.698 : 0.617);
    EXPECT_EQ(d.target_bonds, c < 20 ? 7526 : 12225);
    EXPECT_EQ(d.bonded_sliding_limit, BondedSlidingLimit::adhesive);
    EXPECT_EQ(d.shear_friction, 0.3);               // docs/model.md#protocol, bonding
    EXPECT_EQ(d.fidelity.particle_count, 5206);     // docs/model.md#particles-and-material, paper fidelity
    EXPECT_EQ(d.fidelity.shear_strain_rate, 1e-4);  // docs/model.md#protocol, shear
    EXPECT_EQ(d.fidelity.final_axial_strain, 0.46);
    ASSERT_EQ(study.cases[c].axis_values.size(), 3u);
    EXPECT_EQ(study.cases[c].axis_values[0].key, "density");
  }
  EXPECT_EQ(study.cases[7].axis_values[1].value, "300");
  EXPECT_EQ(study.cases[7].axis_values[2].value, "20");
  EXPECT_EQ(study.analysis.outputs, (std::vector{AnalysisOutput::peak, AnalysisOutput::critical_state}));
}

TEST(StudyFile, QuickStudyIsValidAndSmall) {
  const StudyDefinition study = read_study_file(kStudies / "quick.toml");
  ASSERT_GE(study.cases.size(), 4u);
  EXPECT_LE(study.cases.size(), 8u);
  std::set<DensityClass> densities;
  for (const StudyCase& study_case : study.cases) {
    const Fidelity& knobs = study_case.description.fidelity;
    densities.insert(study_case.description.density);
    EXPECT_EQ(knobs.preset, "draft");
    EXPECT_LE(knobs.particle_count, 300);
    EXPECT_LE(knobs.final_axial_strain, 0.15);
    // The shear, the longest stage of a case, in time steps: εa / (ε̇ Δt). Slow enough to be
    // quasi-static (QuickStudy.EveryShearStartsQuasiStatic), short enough for a first run.
    const double shear_steps =
        knobs.final_axial_strain / (knobs.shear_strain_rate * study_case.description.time_step());
    EXPECT_LT(shear_steps, 200000.0);
  }
  EXPECT_EQ(densities.size(), 2u);  // the structure of the reference study
}

TEST(StudyFile, FidelityStudyTakesEveryKnobFromThePresetAxis) {
  const StudyDefinition study = read_study_file(kStudies / "fidelity.toml");
  std::set<std::string> presets;
  std::set<std::uint64_t> seeds;
  for (const StudyCase& study_case : study.cases) {
    const Fidelity& knobs = study_case.description.fidelity;
    const Fidelity preset = fidelity_preset(knobs.preset);
    SCOPED_TRACE(study_case.name);
    EXPECT_EQ(knobs.particle_count, preset.particle_count);
    EXPECT_EQ(knobs.time_step_factor, preset.time_step_factor);
    EXPECT_EQ(knobs.shear_strain_rate, preset.shear_strain_rate);
    EXPECT_EQ(knobs.equilibration_steps, preset.equilibration_steps);
    presets.insert(knobs.preset);
    seeds.insert(study_case.description.seed);
  }
  EXPECT_EQ(presets, (std::set<std::string>{"paper", "standard", "fast", "draft"}));
  EXPECT_EQ(seeds, (std::set<std::uint64_t>{1, 2, 3}));
  EXPECT_EQ(study.cases.size() % 12, 0u);  // 4 presets × 3 seeds times a subset of the reference matrix
}

const std::string kBaseLines =
    "[base]\n"
    "density = \"loose\"\n"
    "bond_strength = 0\n"
    "confining_pressure_kpa = 100\n";

TEST(StudyFile, ExplicitKnobsOfBaseApplyAfterThePresetOfEachCase) {
  const StudyDefinition study = parse_study_toml(kBaseLines +
                                                     "fidelity.particle_count = 800\n"
                                                     "[matrix]\n"
                                                     "\"fidelity.preset\" = [\"paper\", \"draft\"]\n",
                                                 "study.toml");
  ASSERT_EQ(study.cases.size(), 2u);
  EXPECT_EQ(names_of(study), (std::vector<std::string>{"paper", "draft"}));
  for (const StudyCase& study_case : study.cases) {
    const Fidelity preset = fidelity_preset(study_case.name);
    EXPECT_EQ(study_case.description.fidelity.particle_count, 800);  // base overrides the preset
    EXPECT_EQ(study_case.description.fidelity.time_step_factor, preset.time_step_factor);
    EXPECT_EQ(study_case.description.fidelity.shear_strain_rate, preset.shear_strain_rate);
  }
}

TEST(StudyFile, DottedAxisKeysMayBeQuotedOrNested) {
  for (const std::string matrix :
       {"[matrix]\n\"fidelity.particle_count\" = [1000, 5206]\n", "[matrix]\nfidelity.particle_count = [1000, 5206]\n",
        "[matrix.fidelity]\nparticle_count = [1000, 5206]\n"}) {
    SCOPED_TRACE(matrix);
    const StudyDefinition study = parse_study_toml(kBaseLines + matrix, "study.toml");
    ASSERT_EQ(study.cases.size(), 2u);
    EXPECT_EQ(study.axes[0].key, "fidelity.particle_count");
    EXPECT_EQ(names_of(study), (std::vector<std::string>{"n1000", "n5206"}));
    EXPECT_EQ(study.cases[0].description.fidelity.particle_count, 1000);
    EXPECT_EQ(study.cases[1].description.fidelity.particle_count, 5206);
  }
}

TEST(StudyFile, AxesKeepFileOrderAndNamesUseTheirValues) {
  const StudyDefinition study = parse_study_toml(
      "name = \"order\"\n"
      "[base]\n"
      "name = \"x\"\n"
      "density = \"medium_dense\"\n"
      "[matrix]\n"
      "seed = [2, 1]\n"
      "confining_pressure = [100e3, 250e3]\n"
      "bond_strength = [12.5]\n"
      "\"fidelity.shear_strain_rate\" = [1e-4]\n",
      "study.toml");
  EXPECT_EQ(names_of(study), (std::vector<std::string>{"x-s2-p100-G12.5-rate0.0001", "x-s2-p250-G12.5-rate0.0001",
                                                       "x-s1-p100-G12.5-rate0.0001", "x-s1-p250-G12.5-rate0.0001"}));
  EXPECT_EQ(study.cases[2].description.seed, 1u);
  EXPECT_EQ(study.cases[1].description.confining_pressure, 250e3);
  EXPECT_EQ(study.cases[0].description.generation_friction, 0.1);  // from the density of base
}

TEST(StudyFile, AStudyWithoutMatrixIsOneCase) {
  const StudyDefinition study = parse_study_toml("name = \"single\"\n" + kBaseLines, "study.toml");
  ASSERT_EQ(study.cases.size(), 1u);
  EXPECT_EQ(study.cases[0].name, "single");
  EXPECT_TRUE(study.axes.empty());
}

TEST(StudyFile, AnalysisOutputsAndLabPeaks) {
  const std::filesystem::path folder = std::filesystem::temp_directory_path() / "triax-study-file-test";
  std::filesystem::create_directories(folder);
  std::ofstream(folder / "lab.csv") << "density,sigma3_kpa,q_kpa\nloose,100,250\n";
  const StudyDefinition study = parse_study_toml(kBaseLines +
                                                     "[analysis]\n"
                                                     "outputs = [\"critical_state\", \"peak\"]\n"
                                                     "lab_peaks = \"lab.csv\"\n",
                                                 (folder / "study.toml").string());
  EXPECT_EQ(study.analysis.outputs, (std::vector{AnalysisOutput::peak, AnalysisOutput::critical_state}));
  EXPECT_EQ(study.analysis.lab_peaks, folder / "lab.csv");
  EXPECT_EQ(study.analysis.lab_peaks_sha256.size(), 64u);
  const StudyDefinition peak_only = parse_study_toml(kBaseLines + "[analysis]\noutputs = [\"peak\"]\n", "study.toml");
  EXPECT_EQ(peak_only.analysis.outputs, std::vector{AnalysisOutput::peak});
  EXPECT_TRUE(peak_only.analysis.lab_peaks.empty());
  std::filesystem::remove_all(folder);
}

// docs/early-stop.md: a study that needs only the peak stops its shears once the peak is
// confirmed, unless it sets fidelity.shear_stop itself; one that needs critical states runs them
// to the end.
TEST(StudyFile, APeakOnlyStudyStopsItsShearsAfterThePeak) {
  const auto stops_of = [](const StudyDefinition& study) {
    std::set<ShearStop> stops;
    for (const StudyCase& study_case : study.cases) stops.insert(study_case.description.fidelity.shear_stop);
    return stops;
  };
  const std::set<ShearStop> after_peak{ShearStop::after_peak}, final_strain{ShearStop::final_strain};
  EXPECT_EQ(stops_of(read_study_file(kStudies / "quick.toml")), after_peak);  // outputs = ["peak"]
  EXPECT_EQ(stops_of(read_study_file(kStudies / "paper.toml")), final_strain);
  const std::string peak_only = "[analysis]\noutputs = [\"peak\"]\n";
  EXPECT_EQ(stops_of(parse_study_toml(kBaseLines + peak_only, "study.toml")), after_peak);
  EXPECT_EQ(stops_of(parse_study_toml(kBaseLines, "study.toml")), final_strain);  // all outputs by default
  EXPECT_EQ(stops_of(parse_study_toml(kBaseLines + "[analysis]\noutputs = [\"critical_state\"]\n", "study.toml")),
            final_strain);
  // The study's own choice wins: in [base] (dotted or in a table) or as an axis.
  EXPECT_EQ(stops_of(parse_study_toml(kBaseLines + "fidelity.shear_stop = \"final_strain\"\n" + peak_only, "s.toml")),
            final_strain);
  EXPECT_EQ(
      stops_of(parse_study_toml(kBaseLines + "[base.fidelity]\nshear_stop = \"final_strain\"\n" + peak_only, "s.toml")),
      final_strain);
  const StudyDefinition both = parse_study_toml(
      kBaseLines + "[matrix]\n\"fidelity.shear_stop\" = [\"final_strain\", \"after_peak\"]\n" + peak_only, "s.toml");
  ASSERT_EQ(both.cases.size(), 2u);
  EXPECT_EQ(both.cases[0].name, "final_strain");
  EXPECT_EQ(both.cases[0].description.fidelity.shear_stop, ShearStop::final_strain);
  EXPECT_EQ(both.cases[1].description.fidelity.shear_stop, ShearStop::after_peak);
  // Asking for critical states with an explicit final_strain is fine.
  EXPECT_EQ(error_of(kBaseLines + "fidelity.shear_stop = \"final_strain\"\n"), "");
}

struct MalformedStudy {
  std::string what;
  std::string text;
  std::vector<std::string> expected;  ///< substrings of the error: position, key, value, reason
};

TEST(StudyFile, MalformedStudiesAreRefusedWithKeyValueAndLine) {
  const std::string matrix = kBaseLines + "[matrix]\n";  // the axes below start on line 6
  const std::vector<MalformedStudy> cases{
      {"unknown top-level key",
       "name = \"s\"\nmatirx = 3\n" + kBaseLines,
       {"study.toml:2:1:", "unknown key matirx = 3", "did you mean matrix?"}},
      {"a case parameter outside [base]",
       "bond_strength = 20\n" + kBaseLines,
       {"study.toml:1:1:", "unknown key bond_strength = 20", "belongs in [base]"}},
      {"base not a table", "base = 3\n", {"study.toml:1:8:", "base = 3", "expected a table [base]"}},
      {"empty axis",
       matrix + "bond_strength = []\n",
       {"study.toml:6:17:", "matrix.bond_strength = []", "at least one"}},
      {"axis not a list",
       "[base]\ndensity = \"loose\"\nconfining_pressure_kpa = 100\n[matrix]\nbond_strength = 20\n",
       {"study.toml:5:17:", "matrix.bond_strength = 20", "list of the values"}},
      {"the same axis twice (TOML)",
       matrix + "seed = [1]\nseed = [2]\n",
       {"study.toml:7:", "seed", "TOML syntax error"}},
      {"the same axis quoted and nested",
       matrix + "\"fidelity.particle_count\" = [300]\nfidelity.particle_count = [400]\n",
       {"study.toml:7:", "matrix.fidelity.particle_count = [400]", "a second axis", "study.toml:6:1"}},
      {"axis key not a parameter",
       matrix + "bond_strenght = [0, 10]\n",
       {"study.toml:6:1:", "matrix.bond_strenght = [0, 10]", "not a case parameter", "did you mean bond_strength?"}},
      {"axis key a table of parameters",
       matrix + "fidelity = [\"fast\"]\n",
       {"study.toml:6:1:", "matrix.fidelity = [\"fast\"]", "fidelity.preset"}},
      {"one PSD list without the other",
       matrix + "\"psd.counts\" = [[1, 2]]\n",
       {"study.toml:6:17:", "matrix.\"psd.counts\"[0] = [1, 2]", "[base.psd] needs both diameters_mm and counts"}},
      {"axis over an output",
       matrix + "\"protocol.record_interval\" = [10, 20]\n",
       {"study.toml:6:1:", "[10, 20]", "changes no physics"}},
      {"axis value of the wrong type",
       matrix + "\"fidelity.particle_count\" = [1000, \"many\"]\n",
       {"study.toml:6:36:", "matrix.\"fidelity.particle_count\"[1] = \"many\"", "expected an integer, found a string"}},
      {"axis value out of range",
       matrix + "\"material.poisson_ratio\" = [0.2, 0.5]\n",
       {"study.toml:6:34:", "matrix.\"material.poisson_ratio\"[1] = 0.5", "must be in (-1, 0.5)"}},
      {"axis value not a choice",
       matrix + "\"fidelity.preset\" = [\"paper\", \"fats\"]\n",
       {"study.toml:6:31:", "matrix.\"fidelity.preset\"[1] = \"fats\"", "did you mean \"fast\"?"}},
      {"repeated axis value",
       matrix + "\"material.poisson_ratio\" = [0.2, 0.25, 0.250]\n",
       {"study.toml:6:40:", "matrix.\"material.poisson_ratio\"[2] = 0.25",
        "repeats matrix.\"material.poisson_ratio\"[1]"}},
      {"axis also set in base",
       matrix + "confining_pressure_kpa = [100, 300]\n",
       {"study.toml:6:26:", "matrix.confining_pressure_kpa = [100, 300]", "also set in [base]", "study.toml:4:26"}},
      {"confining pressure in Pa and kPa",
       "[base]\ndensity = \"loose\"\nbond_strength = 0\nconfining_pressure = 1e5\n[matrix]\nconfining_pressure_kpa = "
       "[100, 300]\n",
       {"study.toml:6:27:", "matrix.confining_pressure_kpa[0] = 100", "give the confining pressure once"}},
      {"base value out of range", kBaseLines + "seed = -1\n", {"study.toml:5:8:", "base.seed = -1", "must be ≥ 0"}},
      {"unknown key in base",
       kBaseLines + "bond_strenth = 2\n",
       {"study.toml:5:1:", "unknown key base.bond_strenth = 2", "did you mean base.bond_strength?"}},
      {"missing key",
       "[base]\nbond_strength = 0\n[matrix]\nconfining_pressure_kpa = [100]\n",
       {"study.toml:1:1:", "missing key density"}},
      {"too few spheres for one shear length",
       kBaseLines + "fidelity.particle_count = 100\n[matrix]\n\"fidelity.final_axial_strain\" = [0.1, 0.46]\n",
       {"study.toml:5:27:", "base.fidelity.particle_count = 100", "too few spheres", "(in case ea0.46)",
        "or matrix.\"fidelity.final_axial_strain\" ≤"}},
      {"the same test twice",
       kBaseLines + "[base.fidelity]\nparticle_count = 1000\ntime_step_factor = 0.2\nshear_strain_rate = 1e-4\n"
                    "first_compression_min_steps = 10\nfirst_compression_max_steps = 100\nequilibration_steps = 10\n"
                    "[matrix]\n\"fidelity.preset\" = [\"fast\", \"draft\"]\n",
       {"study.toml:", "cases fast and draft are the same test", "fidelity.preset = \"draft\" against \"fast\""}},
      {"analysis output unknown",
       kBaseLines + "[analysis]\noutputs = [\"peak\", \"peaks\"]\n",
       {"study.toml:6:20:", "analysis.outputs[1] = \"peaks\"", "did you mean peak?"}},
      {"analysis unknown key",
       kBaseLines + "[analysis]\noutput = [\"peak\"]\n",
       {"study.toml:6:1:", "unknown key analysis.output", "did you mean outputs?"}},
      {"lab peaks missing",
       kBaseLines + "[analysis]\nlab_peaks = \"no-such-file.csv\"\n",
       {"study.toml:6:13:", "analysis.lab_peaks = \"no-such-file.csv\"", "cannot read"}},
      {"unknown shear stop",
       kBaseLines + "fidelity.shear_stop = \"early\"\n",
       {"study.toml:5:", "base.fidelity.shear_stop = \"early\"", "\"final_strain\", \"after_peak\""}},
      {"critical states asked for with the shear stopped after the peak (default outputs)",
       kBaseLines + "fidelity.shear_stop = \"after_peak\"\n",
       {"study.toml:5:23:", "base.fidelity.shear_stop = \"after_peak\"", "omitted: every output", "\"critical_state\"",
        "final_axial_strain", "\"final_strain\""}},
      {"critical states asked for with an after_peak axis value",
       matrix + "\"fidelity.shear_stop\" = [\"final_strain\", \"after_peak\"]\n"
                "[analysis]\noutputs = [\"peak\", \"critical_state\"]\n",
       {"study.toml:6:42:", "matrix.\"fidelity.shear_stop\"[1] = \"after_peak\"",
        "analysis.outputs = [\"peak\", \"critical_state\"] asks for \"critical_state\""}},
      {"study name with spaces",
       "name = \"my study\"\n" + kBaseLines,
       {"study.toml:1:8:", "name = \"my study\"", "letters, digits"}},
      {"TOML syntax", "name = \"s\n", {"study.toml:1:", "TOML syntax error"}},
  };
  for (const MalformedStudy& malformed : cases) {
    SCOPED_TRACE(malformed.what + "\n" + malformed.text);
    const std::string error = error_of(malformed.text);
    ASSERT_FALSE(error.empty()) << "accepted";
    for (const std::string& expected : malformed.expected)
      EXPECT_NE(error.find(expected), std::string::npos) << "missing \"" << expected << "\" in:\n" << error;
  }
}

TEST(StudyFile, AllErrorsAreReportedOnceInFileOrder) {
  const std::string error = error_of(
      "[base]\n"
      "density = \"loose\"\n"
      "confining_pressure_kpa = -1\n"  // line 3: in every case, reported once
      "[matrix]\n"
      "bond_strength = [0, -10, 20]\n"  // line 5
      "seed = [1, 2]\n"
      "oops = [1]\n");  // line 7
  std::vector<std::string> lines;
  std::istringstream stream(error);
  for (std::string line; std::getline(stream, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 3u) << error;
  EXPECT_TRUE(lines[0].starts_with("study.toml:3:26: base.confining_pressure_kpa = -1")) << lines[0];
  EXPECT_TRUE(lines[1].starts_with("study.toml:5:21: matrix.bond_strength[1] = -10: must be ≥ 0")) << lines[1];
  EXPECT_TRUE(lines[2].starts_with("study.toml:7:1: matrix.oops = [1]")) << lines[2];
}

/// `text` with the 2nd line of kBaseLines' study replaced, and an axis `seed` of `count` values.
std::string study_with_seeds(std::size_t count, long long first) {
  std::string values;
  for (std::size_t k = 0; k < count; ++k)
    values += fmt::format("{}{}", k ? ", " : "", first + static_cast<long long>(k));
  return kBaseLines + "[matrix]\nseed = [" + values + "]\n";
}

TEST(StudyFile, BoundsOnSizesNamesAndMessages) {
  const std::string huge = error_of(kBaseLines + "fidelity.particle_count = 1000000000000\n");
  EXPECT_NE(huge.find("particle_count = 1000000000000: must be in [1, 1e+09]"), std::string::npos) << huge;
  if (machine_memory_bytes() > 0.0 && machine_memory_bytes() < 1e9 * kBytesPerSphere) {
    const std::string memory = error_of(kBaseLines + "fidelity.particle_count = 1000000000\n");
    EXPECT_NE(memory.find("GB of memory"), std::string::npos) << memory;
  }
  const std::string endless = error_of(kBaseLines + "fidelity.shear_strain_rate = 1e-15\n");
  EXPECT_NE(endless.find("time steps"), std::string::npos) << endless;
  for (const std::string& name : std::vector<std::string>{"../up", "/abs/path", "..", std::string(201, 'n')}) {
    const std::string refused = error_of(fmt::format("[base]\nname = \"{}\"\n", name) + kBaseLines.substr(7));
    EXPECT_NE(refused.find("base.name"), std::string::npos) << refused;
    EXPECT_LT(refused.size(), 400u) << refused;
  }
  EXPECT_EQ(error_of("[base]\nname = \"plain-name_1.a\"\n" + kBaseLines.substr(7)), "");
  // An axis longer than a study may be, refused before its values are compared; its message short.
  const std::string long_axis = error_of(study_with_seeds(kMaximumStudyCases + 1, 0));
  EXPECT_NE(long_axis.find("an axis of 100001 values"), std::string::npos) << long_axis.substr(0, 400);
  EXPECT_LT(long_axis.size(), 400u);
  // Thousands of bad values: a bounded message, the first ones with their positions.
  const std::string many = error_of(study_with_seeds(5000, -5000));
  EXPECT_NE(many.find("study.toml:6:9: matrix.seed[0] = -5000: must be ≥ 0"), std::string::npos) << many.substr(0, 400);
  EXPECT_NE(many.find("more cases have problems"), std::string::npos);
  EXPECT_LT(many.size(), 5000u);
}

TEST(StudyFile, AFolderIsNotAStudyFile) {
  const std::string folder = ::testing::TempDir();
  try {
    read_study_file(folder);
    ADD_FAILURE() << "no error";
  } catch (const CaseFileError& error) {
    EXPECT_NE(std::string(error.what()).find("is a folder, not a study file"), std::string::npos) << error.what();
  }
}

TEST(StudyFile, UnreadableFileIsAnError) {
  EXPECT_THROW(read_study_file(kStudies / "no-such-study.toml"), CaseFileError);
}

// The axis keys are the case-file layout: studies/example-case.toml spells out every key.
TEST(StudyFile, CaseParameterKeysAreTheKeysOfACaseFile) {
  const toml::table example = toml::parse_file((kStudies / "example-case.toml").string());
  // The example gives the pressure in kPa, and leaves the generation friction to its density.
  std::set<std::string> layout{"confining_pressure", "protocol.generation_friction"};
  std::vector<std::pair<std::string, std::string>> example_values;  // key, value as TOML
  for (const auto& [key, node] : example) {
    if (const toml::table* table = node.as_table()) {
      for (const auto& [sub_key, sub_node] : *table) {
        const std::string dotted = fmt::format("{}.{}", key.str(), sub_key.str());
        layout.insert(dotted);
        std::ostringstream value;
        sub_node.visit([&](const auto& typed) { value << typed; });
        example_values.emplace_back(dotted, value.str());
      }
    } else {
      layout.insert(std::string(key.str()));
    }
  }
  std::set<std::string> declared(case_parameter_keys().begin(), case_parameter_keys().end());
  declared.insert(case_output_only_keys().begin(), case_output_only_keys().end());
  EXPECT_EQ(declared, layout);

  // Every table key of the example is accepted as an axis with the example's value.
  for (const auto& [key, value] : example_values) {
    if (std::find(case_output_only_keys().begin(), case_output_only_keys().end(), key) != case_output_only_keys().end())
      continue;
    // The PSD lists go together: an axis over one keeps the other in [base].
    std::string base = kBaseLines;
    if (key == "psd.counts") base += "psd.diameters_mm = [0.15, 0.18, 0.20, 0.22, 0.25, 0.275, 0.30, 0.355]\n";
    if (key == "psd.diameters_mm") base += "psd.counts = [614, 911, 783, 811, 1027, 583, 318, 159]\n";
    const std::string text = base + "[matrix]\n\"" + key + "\" = [" + value + "]\n";
    EXPECT_EQ(error_of(text), "") << text;
  }
}

}  // namespace
}  // namespace triax
