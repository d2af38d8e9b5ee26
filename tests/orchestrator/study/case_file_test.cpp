// Case files: the reference example reads to the values of docs/model.md, every malformed input is
// refused with its key, value and line, and fidelity presets apply under explicit knobs.
#include "orchestrator/study/case_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "engine/protocol/fidelity_presets.h"

namespace triax {
namespace {

/// The error text of parsing `text` as "case.toml" (empty when it parses).
std::string error_of(const std::string& text) {
  try {
    parse_case_toml(text, "case.toml");
  } catch (const CaseFileError& error) {
    return error.what();
  }
  return {};
}

// The smallest valid case; malformed inputs below change one thing in it.
const std::string kMinimalCase =
    "name = \"t\"\n"                   // line 1
    "density = \"loose\"\n"            // line 2
    "bond_strength = 20.0\n"           // line 3
    "confining_pressure_kpa = 300\n";  // line 4

TEST(CaseFile, ThreeHundredSpheresShearTo15PercentButNotTo46) {
  // The cell of 300 reference spheres at solid fraction 0.64 is cbrt(V_solid / 0.64) tall; the
  // shear shortens it by exp(−εa); kLockedColumnHeight largest diameters (0.355 mm) is the floor.
  const CaseDescription accepted =
      parse_case_toml(kMinimalCase + "[fidelity]\nparticle_count = 300\nfinal_axial_strain = 0.15\n", "case.toml");
  EXPECT_GE(smallest_cell_edge(accepted), kLockedColumnHeight * 0.355e-3);
  const std::string refused = error_of(kMinimalCase + "[fidelity]\nparticle_count = 300\nfinal_axial_strain = 0.46\n");
  EXPECT_NE(refused.find("a column of spheres locks"), std::string::npos) << refused;
}

TEST(CaseFile, ExampleCaseReadsToTheReferenceCase) {
  const CaseDescription read = read_case_file(std::filesystem::path(TRIAX_SOURCE_DIR) / "studies/example-case.toml");
  // Expected values from docs/model.md#particles-and-material, #damping, #protocol and #reference-study, written out
  // independently of the defaults.
  EXPECT_EQ(read.name, "loose-G20-p300");
  EXPECT_EQ(read.density, DensityClass::loose);
  EXPECT_EQ(read.bond_strength, 20.0);
  EXPECT_EQ(read.confining_pressure, 300e3);
  EXPECT_EQ(read.seed, 1u);
  EXPECT_EQ(read.material.young_modulus, 70e9);
  EXPECT_EQ(read.material.poisson_ratio, 0.3);
  EXPECT_EQ(read.material.density, 2.605e15);
  const std::vector<std::pair<double, std::int64_t>> psd{{0.15e-3, 614}, {0.18e-3, 911},  {0.20e-3, 783},
                                                         {0.22e-3, 811}, {0.25e-3, 1027}, {0.275e-3, 583},
                                                         {0.30e-3, 318}, {0.355e-3, 159}};
  ASSERT_EQ(read.psd.classes.size(), psd.size());
  for (std::size_t k = 0; k < psd.size(); ++k) {
    EXPECT_EQ(read.psd.classes[k].diameter, psd[k].first) << "class " << k;  // mm → m exactly as written
    EXPECT_EQ(read.psd.classes[k].count, psd[k].second) << "class " << k;
  }
  EXPECT_EQ(read.generation_friction, 0.3);  // loose, no target: the density's default
  EXPECT_EQ(read.shear_friction, 0.3);
  EXPECT_EQ(read.gas_velocity, 0.0);
  EXPECT_EQ(read.target_void_ratio, 0.0);
  EXPECT_EQ(read.target_bonds, 0);
  EXPECT_EQ(read.bonded_sliding_limit, BondedSlidingLimit::adhesive);
  EXPECT_EQ(read.initial_solid_fraction, 0.45);
  EXPECT_EQ(read.first_pressure, 10e3);
  EXPECT_EQ(read.bonding_pressure, 80e3);
  EXPECT_EQ(read.damping_fraction, 0.05);
  EXPECT_FALSE(read.preparation_rotation);
  EXPECT_EQ(read.damping_frequency, 0.5);
  EXPECT_EQ(read.snapshot_strains, (std::vector<double>{0.0, 0.05, 0.10, 0.20, 0.46}));
  EXPECT_EQ(read.record_interval, 0);
  EXPECT_EQ(read.fidelity.preset, "paper");
  EXPECT_EQ(read.fidelity.particle_count, 5206);      // docs/model.md#particles-and-material
  EXPECT_EQ(read.fidelity.shear_strain_rate, 1e-4);   // docs/model.md#protocol, shear
  EXPECT_EQ(read.fidelity.final_axial_strain, 0.46);  // docs/model.md#protocol, shear
  const Fidelity paper = fidelity_preset("paper");
  EXPECT_EQ(read.fidelity.time_step_factor, paper.time_step_factor);
  EXPECT_EQ(read.fidelity.preparation_inertial_number, paper.preparation_inertial_number);
  EXPECT_EQ(read.fidelity.first_compression_min_steps, paper.first_compression_min_steps);
  EXPECT_EQ(read.fidelity.first_compression_max_steps, paper.first_compression_max_steps);
  EXPECT_EQ(read.fidelity.equilibration_steps, paper.equilibration_steps);

  // The example spells out the defaults: it must hash as the case that omits them (when a default
  // changes, update studies/example-case.toml and docs/case-file.md).
  CaseDescription minimal = parse_case_toml(kMinimalCase, "minimal.toml");
  minimal.snapshot_strains = read.snapshot_strains;
  EXPECT_EQ(read.case_canonical_text(), minimal.case_canonical_text());
}

// Existing result databases are caches keyed by this text: a case that runs its shear to the
// final strain (the default, or said explicitly) must keep the text it had before the knob
// fidelity.shear_stop existed, byte for byte. The expected text is written out here, %.17g.
TEST(CaseFile, DefaultShearStopKeepsTheCanonicalTextOfBefore) {
  const std::string before = std::string("model=") + kModelVersion +
                             "\n"
                             "material.young_modulus=70000000000\n"
                             "material.poisson_ratio=0.29999999999999999\n"
                             "material.density=2605000000000000\n"
                             "psd=0.00014999999999999999:614\n"
                             "psd=0.00018000000000000001:911\n"
                             "psd=0.00020000000000000001:783\n"
                             "psd=0.00022000000000000001:811\n"
                             "psd=0.00025000000000000001:1027\n"
                             "psd=0.00027500000000000002:583\n"
                             "psd=0.00029999999999999997:318\n"
                             "psd=0.00035500000000000001:159\n"
                             "density=medium_dense\n"
                             "generation_friction=0.10000000000000001\n"
                             "shear_friction=0.29999999999999999\n"
                             "seed=1\n"
                             "initial_solid_fraction=0.45000000000000001\n"
                             "first_pressure=10000\n"
                             "bonding_pressure=80000\n"
                             "damping_fraction=0.050000000000000003\n"
                             "damping_frequency=0.5\n"
                             "gas_velocity=0\n"
                             "particle_count=5206\n"
                             "time_step_factor=0.20000000000000001\n"
                             "preparation_inertial_number=0.01\n"
                             "first_compression_min_steps=20000\n"
                             "first_compression_max_steps=1000000\n"
                             "equilibration_steps=5000\n"
                             "bond_strength=0\n"
                             "confining_pressure=100000\n"
                             "bonded_sliding_limit=adhesive\n"
                             "shear_strain_rate=0.0001\n"
                             "final_axial_strain=0.46000000000000002\n"
                             "shear_record_strain=0.001\n";
  // (A shear at the preparation's c, 0.2, as every shear was before the shear had a c of its own;
  // the lines added below go on in its [fidelity] table.)
  const std::string minimal =
      "density = \"medium_dense\"\nbond_strength = 0\nconfining_pressure_kpa = 100\n"
      "[fidelity]\nshear_time_step_factor = 0.2\n";
  const CaseDescription by_default = parse_case_toml(minimal, "case.toml");
  EXPECT_EQ(by_default.fidelity.shear_stop, ShearStop::final_strain);
  EXPECT_EQ(by_default.case_canonical_text(), before);
  const CaseDescription spelled = parse_case_toml(minimal + "shear_stop = \"final_strain\"\n", "case.toml");
  EXPECT_EQ(spelled.case_canonical_text(), before);

  // after_peak is another test: its text adds the rule and its numbers, after the old text; the
  // prepared sample is the same (the stop plays no part before the shear).
  const CaseDescription early = parse_case_toml(minimal + "shear_stop = \"after_peak\"\n", "case.toml");
  EXPECT_EQ(early.fidelity.shear_stop, ShearStop::after_peak);
  const std::string text = early.case_canonical_text();
  ASSERT_TRUE(text.starts_with(before)) << text;
  EXPECT_EQ(text.substr(before.size()),
            "shear_stop=after_peak\npeak_drop=0.10000000000000001\npeak_strain_window=0.029999999999999999\n"
            "peak_rows=3\npeak_minimum_strain=0.050000000000000003\n");
  EXPECT_EQ(early.preparation_canonical_text(), by_default.preparation_canonical_text());
  // A preset replaces the knobs, the explicit shear_stop beside it still applies.
  const CaseDescription preset =
      parse_case_toml(minimal + "shear_stop = \"after_peak\"\npreset = \"draft\"\n", "case.toml");
  EXPECT_EQ(preset.fidelity.shear_stop, ShearStop::after_peak);
}

// docs/preparation.md: targets = "paper" gives the paper's e and bond count of the density, the bonds
// scaled to the sphere count; a target makes the density's targeted knobs the defaults; explicit
// keys win.
TEST(CaseFile, PreparationTargetsAndTheirKnobs) {
  const std::string head = "bond_strength = 10\nconfining_pressure_kpa = 300\n";
  const CaseDescription loose =
      parse_case_toml(head + "density = \"loose\"\n[protocol]\ntargets = \"paper\"\n", "case.toml");
  EXPECT_EQ(loose.target_void_ratio, 0.698);
  EXPECT_EQ(loose.target_bonds, 7526);
  EXPECT_EQ(loose.generation_friction, preparation_defaults(DensityClass::loose).generation_friction);
  EXPECT_EQ(loose.gas_velocity, 1e-6);
  EXPECT_EQ(loose.target_void_ratio_offset, 0.004);
  const CaseDescription dense = parse_case_toml(
      head + "density = \"medium_dense\"\n[protocol]\ntargets = \"paper\"\n[fidelity]\nparticle_count = 2603\n",
      "case.toml");
  EXPECT_EQ(dense.target_void_ratio, 0.617);
  EXPECT_EQ(dense.target_bonds, 6113);  // 12 225 · 2603/5206 = 6112.5, rounded half away from zero
  EXPECT_EQ(dense.generation_friction, 0.1);
  EXPECT_EQ(dense.gas_velocity, 0.0);
  EXPECT_EQ(dense.target_void_ratio_offset, 0.003);
  const CaseDescription set = parse_case_toml(head +
                                                  "density = \"loose\"\n[protocol]\ntargets = \"paper\"\n"
                                                  "target_void_ratio = 0.75\ngeneration_friction = 0.3\n"
                                                  "gas_velocity = 0\nbonded_sliding_limit = \"adhesive\"\n",
                                              "case.toml");
  EXPECT_EQ(set.target_void_ratio, 0.75);
  EXPECT_EQ(set.target_bonds, 7526);
  EXPECT_EQ(set.generation_friction, 0.3);
  EXPECT_EQ(set.gas_velocity, 0.0);
  EXPECT_EQ(set.bonded_sliding_limit, BondedSlidingLimit::adhesive);
  const CaseDescription untargeted = parse_case_toml(head + "density = \"loose\"\n", "case.toml");
  EXPECT_EQ(untargeted.generation_friction, 0.3);  // the paper's μ without a target
  EXPECT_NE(case_key(set), case_key(untargeted));
}

TEST(CaseFile, UnitsAndDefaults) {
  const CaseDescription pascals = parse_case_toml(
      "density = \"medium_dense\"\nbond_strength = 0\nconfining_pressure = 1e6\n", "/some/dir/dense-p1000.toml");
  EXPECT_EQ(pascals.name, "dense-p1000");  // the file's stem
  EXPECT_EQ(pascals.confining_pressure, 1e6);
  EXPECT_EQ(pascals.bond_strength, 0.0);        // an integer where a float is expected
  EXPECT_EQ(pascals.generation_friction, 0.1);  // medium dense, docs/model.md#protocol, generation
  EXPECT_EQ(pascals.shear_friction, 0.3);
  EXPECT_EQ(pascals.psd.classes.size(), 8u);  // the reference PSD

  EXPECT_EQ(pascals.bonded_sliding_limit, BondedSlidingLimit::adhesive);  // docs/reference-study.md
  EXPECT_EQ(pascals.target_void_ratio, 0.0);                              // no targets
  EXPECT_EQ(pascals.gas_velocity, 0.0);

  const CaseDescription set = parse_case_toml(
      "density = \"medium_dense\"\nbond_strength = 10\nconfining_pressure_kpa = 0.5\n"
      "[protocol]\ngeneration_friction = 0.2\nfirst_pressure_kpa = 12.5\n"
      "[psd]\ndiameters_mm = [0.2, 0.3]\ncounts = [3, 1]\n",
      "case.toml");
  EXPECT_EQ(set.confining_pressure, 500.0);  // below the bonding pressure is allowed
  EXPECT_EQ(set.generation_friction, 0.2);   // explicit beats the density's default
  EXPECT_EQ(set.first_pressure, 12.5e3);
  ASSERT_EQ(set.psd.classes.size(), 2u);
  EXPECT_EQ(set.psd.classes[0].diameter, 0.2e-3);
  EXPECT_EQ(set.psd.classes[1].count, 1);
}

struct Malformed {
  const char* what;
  std::string text;
  std::vector<std::string> expected;  ///< each must appear in the error: key, value, "case.toml:line:"
};

class CaseFileMalformed : public ::testing::TestWithParam<Malformed> {};

TEST_P(CaseFileMalformed, IsRefusedNamingKeyValueAndLine) {
  const Malformed& input = GetParam();
  const std::string error = error_of(input.text);
  ASSERT_FALSE(error.empty()) << input.what << ": accepted\n" << input.text;
  for (const std::string& piece : input.expected)
    EXPECT_NE(error.find(piece), std::string::npos) << input.what << ": no \"" << piece << "\" in\n" << error;
}

std::string with(const std::string& lines) { return kMinimalCase + lines; }  // added lines start at line 5

INSTANTIATE_TEST_SUITE_P(
    CaseFileInputs, CaseFileMalformed,
    ::testing::Values(
        Malformed{"unknown key", with("colour = \"red\"\n"), {"case.toml:5:", "colour", "\"red\"", "unknown key"}},
        Malformed{"typo'd key",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strenght = 20.0\nconfining_pressure_kpa = 300\n",
                  {"case.toml:3:", "bond_strenght", "20", "did you mean bond_strength?"}},
        Malformed{"typo'd key in a table",
                  with("[fidelity]\npartcle_count = 500\n"),
                  {"case.toml:6:", "fidelity.partcle_count", "500", "did you mean fidelity.particle_count?"}},
        Malformed{"key in the wrong table",
                  with("particle_count = 500\n"),
                  {"case.toml:5:", "particle_count = 500", "did you mean fidelity.particle_count?"}},
        Malformed{"string for a number",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = \"twenty\"\n"
                  "confining_pressure_kpa = 300\n",
                  {"case.toml:3:", "bond_strength", "\"twenty\"", "expected a number, found a string"}},
        Malformed{"float for an integer",
                  with("[fidelity]\nparticle_count = 500.5\n"),
                  {"case.toml:6:", "fidelity.particle_count", "500.5", "expected an integer"}},
        Malformed{"table expected", with("material = 3\n"), {"case.toml:5:", "material = 3", "expected a table"}},
        Malformed{"unknown density",
                  "name = \"t\"\ndensity = \"lose\"\nbond_strength = 20.0\n"
                  "confining_pressure_kpa = 300\n",
                  {"case.toml:2:", "density", "\"lose\"", "\"loose\", \"medium_dense\"", "did you mean \"loose\""}},
        Malformed{"negative confining pressure",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = 20.0\nconfining_pressure = -300e3\n",
                  {"case.toml:4:", "confining_pressure", "-300000", "must be > 0"}},
        Malformed{"zero confining pressure",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = 20.0\nconfining_pressure_kpa = 0\n",
                  {"case.toml:4:", "confining_pressure_kpa = 0", "must be > 0"}},
        Malformed{
            "both confining pressure forms",
            with("confining_pressure = 300e3\n"),
            {"case.toml:4:", "confining_pressure_kpa = 300", "confining_pressure = 300000", "case.toml:5:", "once"}},
        Malformed{"no confining pressure",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = 20.0\n",
                  {"case.toml:1:", "confining_pressure", "missing"}},
        Malformed{"negative first pressure",
                  with("[protocol]\nfirst_pressure_kpa = -10\n"),
                  {"case.toml:6:", "protocol.first_pressure_kpa", "-10", "must be > 0"}},
        Malformed{"zero bonding pressure",
                  with("[protocol]\nbonding_pressure_kpa = 0\n"),
                  {"case.toml:6:", "protocol.bonding_pressure_kpa", "= 0", "must be > 0"}},
        Malformed{"negative bond strength",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = -1.5\nconfining_pressure_kpa = 300\n",
                  {"case.toml:3:", "bond_strength", "-1.5", "must be ≥ 0"}},
        Malformed{"infinite bond strength",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = inf\nconfining_pressure_kpa = 300\n",
                  {"case.toml:3:", "bond_strength", "inf", "finite"}},
        Malformed{"Poisson ratio of 0.5",
                  with("[material]\npoisson_ratio = 0.5\n"),
                  {"case.toml:6:", "material.poisson_ratio", "0.5", "(-1, 0.5)"}},
        Malformed{"Poisson ratio below -1",
                  with("[material]\npoisson_ratio = -1.2\n"),
                  {"case.toml:6:", "material.poisson_ratio", "-1.2", "(-1, 0.5)"}},
        Malformed{"zero Young's modulus",
                  with("[material]\nyoung_modulus = 0\n"),
                  {"case.toml:6:", "material.young_modulus", "= 0", "must be > 0"}},
        Malformed{"negative density",
                  with("[material]\ndensity = -2605.0\n"),
                  {"case.toml:6:", "material.density", "-2605", "must be > 0"}},
        Malformed{"negative generation friction",
                  with("[protocol]\ngeneration_friction = -0.1\n"),
                  {"case.toml:6:", "protocol.generation_friction", "-0.1", "must be ≥ 0"}},
        Malformed{"target void ratio above 3",
                  with("[protocol]\ntarget_void_ratio = 3.5\n"),
                  {"case.toml:6:", "protocol.target_void_ratio", "3.5", "[0, 3]"}},
        Malformed{"negative target bonds",
                  with("[protocol]\ntarget_bonds = -5\n"),
                  {"case.toml:6:", "protocol.target_bonds", "-5", "must be ≥ 0"}},
        Malformed{"negative gas velocity",
                  with("[protocol]\ngas_velocity = -1e-6\n"),
                  {"case.toml:6:", "protocol.gas_velocity", "-1e-06", "must be ≥ 0"}},
        Malformed{"unknown targets preset",
                  with("[protocol]\ntargets = \"lab\"\n"),
                  {"case.toml:6:", "protocol.targets", "lab", "paper"}},
        Malformed{"unknown sliding limit",
                  with("[protocol]\nbonded_sliding_limit = \"thornton\"\n"),
                  {"case.toml:6:", "protocol.bonded_sliding_limit", "thornton", "adhesive"}},
        Malformed{"negative shear friction",
                  with("[protocol]\nshear_friction = -0.3\n"),
                  {"case.toml:6:", "protocol.shear_friction", "-0.3", "must be ≥ 0"}},
        Malformed{"too few particles",
                  with("[fidelity]\nparticle_count = 30\n"),
                  {"case.toml:6:", "fidelity.particle_count", "30", "must be ≥ 50", "twice the interaction range",
                   "0.725 mm"}},
        Malformed{"too few particles for the whole shear",
                  with("[fidelity]\nparticle_count = 100\n"),
                  {"case.toml:6:", "fidelity.particle_count", "100", "use particle_count ≥", "final_axial_strain ≤"}},
        Malformed{"too few particles for a shear that would lock a column",
                  with("[fidelity]\nparticle_count = 300\n"),
                  {"case.toml:6:", "fidelity.particle_count", "300", "locks across the cell", "below 3",
                   "final_axial_strain ≤ 0.3"}},
        Malformed{"time step factor above the stability bound",
                  with("[fidelity]\ntime_step_factor = 0.6\n"),
                  {"case.toml:6:", "fidelity.time_step_factor", "0.6", "(0, 0.5]", "stability"}},
        Malformed{"zero time step factor",
                  with("[fidelity]\ntime_step_factor = 0\n"),
                  {"case.toml:6:", "fidelity.time_step_factor", "= 0", "(0, 0.5]"}},
        Malformed{"shear time step factor above the stability bound",
                  with("[fidelity]\nshear_time_step_factor = 0.55\n"),
                  {"case.toml:6:", "fidelity.shear_time_step_factor", "0.55", "(0, 0.5]", "stability"}},
        Malformed{"final strain beyond 0.7",
                  with("[fidelity]\nfinal_axial_strain = 0.8\n"),
                  {"case.toml:6:", "fidelity.final_axial_strain", "0.8", "(0, 0.7]"}},
        Malformed{"zero final strain",
                  with("[fidelity]\nfinal_axial_strain = 0.0\n"),
                  {"case.toml:6:", "fidelity.final_axial_strain", "= 0", "(0, 0.7]"}},
        Malformed{"shear rate too fast",
                  with("[fidelity]\nshear_strain_rate = 0.2\n"),
                  {"case.toml:6:", "fidelity.shear_strain_rate", "0.2", "(0, 0.1]"}},
        Malformed{"zero shear rate",
                  with("[fidelity]\nshear_strain_rate = 0\n"),
                  {"case.toml:6:", "fidelity.shear_strain_rate", "= 0", "(0, 0.1]"}},
        Malformed{"solid fraction too high",
                  with("[protocol]\ninitial_solid_fraction = 0.7\n"),
                  {"case.toml:6:", "protocol.initial_solid_fraction", "0.7", "(0, 0.6]"}},
        Malformed{"zero solid fraction",
                  with("[protocol]\ninitial_solid_fraction = 0\n"),
                  {"case.toml:6:", "protocol.initial_solid_fraction", "= 0", "(0, 0.6]"}},
        Malformed{"snapshot beyond the final strain",
                  with("[protocol]\nsnapshot_strains = [0.1, 0.5]\n"),
                  {"case.toml:6:", "protocol.snapshot_strains[1]", "0.5", "[0, 0.46]"}},
        Malformed{"negative snapshot strain",
                  with("[protocol]\nsnapshot_strains = [-0.1]\n"),
                  {"case.toml:6:", "protocol.snapshot_strains[0]", "-0.1", "must be ≥ 0"}},
        Malformed{"PSD lists of different lengths",
                  with("[psd]\ndiameters_mm = [0.2, 0.3]\ncounts = [5]\n"),
                  {"case.toml:7:", "psd.counts", "[5]", "psd.diameters_mm has 2 entries"}},
        Malformed{"non-positive diameter",
                  with("[psd]\ndiameters_mm = [0.2, 0.0]\ncounts = [5, 5]\n"),
                  {"case.toml:6:", "psd.diameters_mm[1]", "= 0", "must be > 0"}},
        Malformed{"zero count",
                  with("[psd]\ndiameters_mm = [0.2, 0.3]\ncounts = [5, 0]\n"),
                  {"case.toml:7:", "psd.counts[1]", "= 0", "must be ≥ 1"}},
        Malformed{"diameters without counts",
                  with("[psd]\ndiameters_mm = [0.2, 0.3]\n"),
                  {"case.toml:5:", "[psd]", "counts"}},
        Malformed{"unknown preset",
                  with("[fidelity]\npreset = \"quick\"\n"),
                  {"case.toml:6:", "fidelity.preset", "\"quick\"", "\"paper\", \"standard\", \"fast\", \"draft\""}},
        Malformed{"unknown shear stop",
                  with("[fidelity]\nshear_stop = \"after-peak\"\n"),
                  {"case.toml:6:", "fidelity.shear_stop", "\"after-peak\"", "\"final_strain\", \"after_peak\"",
                   "did you mean \"after_peak\"?"}},
        Malformed{"shear stop not a string",
                  with("[fidelity]\nshear_stop = true\n"),
                  {"case.toml:6:", "fidelity.shear_stop", "expected a string"}},
        Malformed{"preparation rotation not a boolean",
                  with("[protocol]\npreparation_rotation = \"yes\"\n"),
                  {"case.toml:6:", "protocol.preparation_rotation", "\"yes\"", "expected true or false"}},
        Malformed{"maximum below minimum steps",
                  with("[fidelity]\nfirst_compression_min_steps = 5000\nfirst_compression_max_steps = 100\n"),
                  {"case.toml:7:", "fidelity.first_compression_max_steps = 100", "5000"}},
        Malformed{"syntax error",
                  "name = \"t\"\ndensity = \"loose\"\nbond_strength = = 20\n",
                  {"case.toml:3:", "TOML syntax error"}}),
    [](const ::testing::TestParamInfo<Malformed>& info) {
      std::string name;
      for (const char c : std::string(info.param.what)) name += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
      return name;
    });

TEST(CaseFile, ReportsEveryErrorOnItsOwnLine) {
  const std::string error = error_of(
      "name = \"t\"\ndensity = \"loose\"\nbond_strength = -1\nconfining_pressure_kpa = 300\n"
      "[material]\npoisson_ratio = 0.7\n[fidelity]\ntime_step_factor = 2\n");
  EXPECT_NE(error.find("case.toml:3:"), std::string::npos) << error;
  EXPECT_NE(error.find("\ncase.toml:6:"), std::string::npos) << error;
  EXPECT_NE(error.find("\ncase.toml:8:"), std::string::npos) << error;
  EXPECT_EQ(std::count(error.begin(), error.end(), '\n'), 2) << error;
}

TEST(CaseFile, UnreadableFileIsNamed) {
  try {
    read_case_file("/nonexistent/case.toml");
    FAIL() << "no error";
  } catch (const CaseFileError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent/case.toml"), std::string::npos) << error.what();
  }
}

TEST(CaseFile, StudyTablesReuseTheLayoutWithAPrefix) {
  const toml::table study =
      toml::parse(std::string_view("[base]\ndensity = \"loose\"\nbond_strenght = 3\n"), std::string_view("study.toml"));
  CaseDescription description;
  try {
    apply_case_table(*study["base"].as_table(), description, "study.toml", "base");
    FAIL() << "no error";
  } catch (const CaseFileError& error) {
    EXPECT_NE(std::string(error.what()).find("study.toml:3:"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("base.bond_strenght"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("did you mean base.bond_strength?"), std::string::npos) << error.what();
  }
}

TEST(FidelityPreset, PresetsHoldTheirKnobs) {
  const Fidelity paper = fidelity_preset("paper");
  const Fidelity defaults;
  EXPECT_EQ(paper.particle_count, defaults.particle_count);
  EXPECT_EQ(paper.shear_strain_rate, defaults.shear_strain_rate);
  const Fidelity draft = fidelity_preset("draft");
  EXPECT_EQ(draft.preset, "draft");
  EXPECT_EQ(draft.particle_count, 500);
  EXPECT_EQ(draft.shear_strain_rate, 1e-3);
  EXPECT_EQ(draft.time_step_factor, 0.3);
  EXPECT_EQ(draft.first_compression_min_steps, 2000);
  EXPECT_EQ(draft.first_compression_max_steps, 100000);
  EXPECT_EQ(draft.equilibration_steps, 1000);
  EXPECT_EQ(draft.final_axial_strain, defaults.final_axial_strain);
  EXPECT_EQ(fidelity_preset("standard").particle_count, 2000);
  EXPECT_EQ(fidelity_preset("fast").time_step_factor, 0.25);
}

TEST(FidelityPreset, UnknownNameListsTheAllowedOnes) {
  try {
    (void)fidelity_preset("quick");
    FAIL() << "no error";
  } catch (const std::invalid_argument& error) {
    const std::string text = error.what();
    for (const auto name : kFidelityPresetNames) EXPECT_NE(text.find(name), std::string::npos) << text;
    EXPECT_NE(text.find("quick"), std::string::npos) << text;
  }
}

TEST(CaseFile, PresetAppliesAndExplicitKnobsOverrideIt) {
  const CaseDescription fast = parse_case_toml(with("[fidelity]\npreset = \"fast\"\n"), "case.toml");
  EXPECT_EQ(fast.fidelity.preset, "fast");
  EXPECT_EQ(fast.fidelity.particle_count, 1000);
  EXPECT_EQ(fast.fidelity.shear_strain_rate, 5e-4);
  EXPECT_EQ(fast.fidelity.time_step_factor, 0.25);
  EXPECT_EQ(fast.fidelity.first_compression_min_steps, 5000);
  EXPECT_EQ(fast.fidelity.first_compression_max_steps, 200000);
  EXPECT_EQ(fast.fidelity.equilibration_steps, 2000);

  // Knob before the preset in the file: still overrides it.
  const CaseDescription tuned = parse_case_toml(with("[fidelity]\nparticle_count = 800\nfinal_axial_strain = "
                                                     "0.3\npreset = \"draft\"\nequilibration_steps = 1500\n"),
                                                "case.toml");
  EXPECT_EQ(tuned.fidelity.preset, "draft");
  EXPECT_EQ(tuned.fidelity.particle_count, 800);
  EXPECT_EQ(tuned.fidelity.final_axial_strain, 0.3);
  EXPECT_EQ(tuned.fidelity.equilibration_steps, 1500);
  EXPECT_EQ(tuned.fidelity.shear_strain_rate, 1e-3);  // from the preset
  EXPECT_EQ(tuned.fidelity.time_step_factor, 0.3);

  // The shear's own c: read, and only in the case's key, not in the prepared sample's.
  const CaseDescription own_shear = parse_case_toml(with("[fidelity]\nshear_time_step_factor = 0.4\n"), "case.toml");
  const CaseDescription plain = parse_case_toml(with("[fidelity]\nshear_time_step_factor = 0.2\n"), "case.toml");
  EXPECT_EQ(own_shear.fidelity.shear_time_step_factor, 0.4);
  EXPECT_DOUBLE_EQ(own_shear.shear_time_step() / own_shear.time_step(), 0.4 / own_shear.fidelity.time_step_factor);
  EXPECT_EQ(own_shear.preparation_canonical_text(), plain.preparation_canonical_text());
  EXPECT_NE(own_shear.case_canonical_text().find("shear_time_step_factor=0.4"), std::string::npos);
  EXPECT_EQ(plain.case_canonical_text().find("shear_time_step_factor"), std::string::npos);
}

TEST(CaseFile, CellThicknessBoundFollowsTheGeometry) {
  // Independent arithmetic: N spheres of the reference PSD at solid fraction 0.64 fill a cube of
  // edge (N v̄ / 0.64)^(1/3), v̄ the mean sphere volume; the shear shortens it by exp(−εf).
  CaseDescription description;
  description.fidelity.particle_count = 500;
  double reference_volume = 0.0;
  for (const auto& [diameter_mm, count] : std::vector<std::pair<double, int>>{
           {0.15, 614}, {0.18, 911}, {0.20, 783}, {0.22, 811}, {0.25, 1027}, {0.275, 583}, {0.30, 318}, {0.355, 159}})
    reference_volume += 3.14159265358979 / 6.0 * std::pow(diameter_mm * 1e-3, 3) * count;
  const double edge = std::cbrt(500.0 * reference_volume / 5206.0 / 0.64) * std::exp(-0.46);
  EXPECT_NEAR(smallest_cell_edge(description), edge, 1e-3 * edge);
  EXPECT_NEAR(minimum_cell_edge(description), 2.0 * (0.355e-3 + 0.05 * 0.15e-3), 1e-12);
}

}  // namespace
}  // namespace triax
