// The stage graph of a study: shared preparations, one node per case, one fit; keys that are the
// SHA-256 of what a node computes, stable across parses, changed by every physics parameter and
// by none of the labels. SHA-256 itself against the FIPS 180-2 vectors.
#include "orchestrator/study/stage_graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "engine/core/content_hash.h"
#include "orchestrator/study/study_file.h"

namespace triax {
namespace {

const std::filesystem::path kStudies = std::filesystem::path(TRIAX_SOURCE_DIR) / "studies";

bool is_hex_key(const std::string& key) {
  return key.size() == 64 &&
         std::all_of(key.begin(), key.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

std::vector<std::string> keys_of(const StageGraph& graph) {
  std::vector<std::string> keys;
  for (const StageNode& node : graph.nodes) keys.push_back(node.key);
  return keys;
}

TEST(StageGraph, PaperStudyHas40CasesOn2SharedPreparationsAndOneFit) {
  const StageGraph graph = expand(read_study_file(kStudies / "paper.toml"));
  const auto preparations = graph.of_kind(NodeKind::preparation);
  const auto cases = graph.of_kind(NodeKind::triaxial_case);
  const auto fits = graph.of_kind(NodeKind::analysis);
  ASSERT_EQ(preparations.size(), 2u);  // one sample per density (docs/model.md#protocol, after bonding)
  ASSERT_EQ(cases.size(), 40u);
  ASSERT_EQ(fits.size(), 1u);
  EXPECT_EQ(graph.nodes.size(), 43u);

  std::set<std::string> distinct;
  for (const StageNode& node : graph.nodes) {
    EXPECT_TRUE(is_hex_key(node.key)) << node.key;
    distinct.insert(node.key);
  }
  EXPECT_EQ(distinct.size(), graph.nodes.size());

  EXPECT_EQ(preparations[0]->label, "loose");
  EXPECT_EQ(preparations[1]->label, "medium_dense");
  for (const StageNode* preparation : preparations) {
    EXPECT_TRUE(preparation->depends_on.empty());
    ASSERT_TRUE(preparation->description.has_value());
  }
  std::map<std::string, int> cases_per_preparation;
  for (const StageNode* node : cases) {
    ASSERT_EQ(node->depends_on.size(), 1u);
    const StageNode* preparation = graph.find(node->depends_on[0]);
    ASSERT_NE(preparation, nullptr);
    EXPECT_EQ(preparation->kind, NodeKind::preparation);
    ASSERT_TRUE(node->description.has_value());
    EXPECT_EQ(preparation->label, to_string(node->description->density));
    EXPECT_EQ(preparation->canonical_text, node->description->preparation_canonical_text());
    EXPECT_EQ(node->canonical_text, node->description->case_canonical_text());
    EXPECT_EQ(node->label, node->description->name);
    // Nodes come after what they depend on.
    EXPECT_LT(preparation - graph.nodes.data(), node - graph.nodes.data());
    ++cases_per_preparation[preparation->key];
  }
  for (const auto& [key, count] : cases_per_preparation) EXPECT_EQ(count, 20);

  std::vector<std::string> case_keys;
  for (const StageNode* node : cases) case_keys.push_back(node->key);
  std::vector<std::string> fit_inputs = fits[0]->depends_on;
  std::sort(case_keys.begin(), case_keys.end());
  std::sort(fit_inputs.begin(), fit_inputs.end());
  EXPECT_EQ(fit_inputs, case_keys);
  EXPECT_EQ(fits[0]->label, "paper-fit");
  EXPECT_EQ(graph.nodes.back().kind, NodeKind::analysis);
}

TEST(StageGraph, KeysAreTheHashOfKindAndCanonicalTextAndStableAcrossParses) {
  const StageGraph first = expand(read_study_file(kStudies / "paper.toml"));
  const StageGraph second = expand(read_study_file(kStudies / "paper.toml"));
  EXPECT_EQ(keys_of(first), keys_of(second));
  for (const StageNode& node : first.nodes) {
    EXPECT_EQ(node.key, sha256_hex(std::string(to_string(node.kind)) + "\n" + node.canonical_text));
    EXPECT_NE(node.canonical_text.find(kModelVersion), std::string::npos) << to_string(node.kind);
  }
}

TEST(StageGraph, QuickAndFidelityStudiesSharePreparationsPerSample) {
  const StageGraph quick = expand(read_study_file(kStudies / "quick.toml"));
  EXPECT_EQ(quick.of_kind(NodeKind::preparation).size(), 2u);
  EXPECT_EQ(quick.of_kind(NodeKind::analysis).size(), 1u);

  const StudyDefinition fidelity_study = read_study_file(kStudies / "fidelity.toml");
  const StageGraph fidelity = expand(fidelity_study);
  // one sample per density, preset (particle count, time step, budgets) and seed
  EXPECT_EQ(fidelity.of_kind(NodeKind::preparation).size(), 2u * 4u * 3u);
  EXPECT_EQ(fidelity.of_kind(NodeKind::triaxial_case).size(), fidelity_study.cases.size());
  EXPECT_EQ(fidelity.of_kind(NodeKind::preparation)[0]->label, "loose-paper-s1");
}

/// A one-case study: the lines of [base] below (dotted keys), each replaced by the line of
/// `changed_lines` that sets the same key, and the other changed lines added.
std::string one_case_study(const std::string& changed_lines, const std::string& name = "probe") {
  const std::vector<std::string> defaults{"density = \"loose\"", "bond_strength = 20", "confining_pressure_kpa = 300",
                                          "fidelity.preset = \"fast\""};
  std::string text = "name = \"" + name + "\"\n[base]\n";
  for (const std::string& line : defaults) {
    const std::string key = line.substr(0, line.find(' '));
    const bool replaced =
        changed_lines.starts_with(key + " = ") || changed_lines.find("\n" + key + " = ") != std::string::npos;
    if (!replaced) text += line + "\n";
  }
  return text + changed_lines;
}

struct Keys {
  std::string preparation, test, fit;
};

Keys keys_of_study(const std::string& text) {
  const StageGraph graph = expand(parse_study_toml(text, "probe.toml"));
  return {graph.of_kind(NodeKind::preparation).at(0)->key, graph.of_kind(NodeKind::triaxial_case).at(0)->key,
          graph.of_kind(NodeKind::analysis).at(0)->key};
}

TEST(StageGraph, EveryPhysicsParameterChangesTheKeysOfWhatDependsOnIt) {
  // The reference values are the defaults (docs/case-file.md); each line sets one parameter to
  // another value. `prepared` says whether the prepared sample depends on it (docs/model.md#protocol).
  const Keys reference = keys_of_study(one_case_study(""));
  struct Change {
    std::string line;
    bool prepared;
  };
  const std::vector<Change> changes{
      {"bond_strength = 30\n", false},  // Γ
      {"confining_pressure_kpa = 500\n", false},
      {"fidelity.shear_strain_rate = 2e-4\n", false},
      {"fidelity.final_axial_strain = 0.3\n", false},
      {"seed = 2\n", true},
      {"density = \"medium_dense\"\n", true},
      {"material.young_modulus = 60e9\n", true},
      {"material.poisson_ratio = 0.25\n", true},
      {"psd.diameters_mm = [0.15, 0.18, 0.20, 0.22, 0.25, 0.275, 0.30, 0.355]\n"
       "psd.counts = [614, 911, 783, 811, 1027, 583, 318, 160]\n",
       true},                                       // one PSD count
      {"fidelity.time_step_factor = 0.2\n", true},  // "fast" has 0.25
      {"fidelity.particle_count = 1200\n", true},
      {"protocol.shear_friction = 0.4\n", true},
      {"protocol.bonding_pressure_kpa = 90\n", true},
  };
  std::set<std::string> case_keys{reference.test};
  for (const Change& change : changes) {
    const std::string text = one_case_study(change.line);
    SCOPED_TRACE(text);
    const Keys changed = keys_of_study(text);
    EXPECT_NE(changed.test, reference.test);
    EXPECT_NE(changed.fit, reference.fit);
    if (change.prepared)
      EXPECT_NE(changed.preparation, reference.preparation);
    else
      EXPECT_EQ(changed.preparation, reference.preparation);
    EXPECT_TRUE(case_keys.insert(changed.test).second) << "two changes gave the same key";
  }
}

TEST(StageGraph, LabelsAndOutputOnlyKeysDoNotEnterKeys) {
  const Keys reference = keys_of_study(one_case_study(""));
  for (const std::string& text :
       {one_case_study("", "renamed"), one_case_study("name = \"another-label\"\n"),
        "description = \"words\"\n" + one_case_study(""), one_case_study("protocol.record_interval = 100\n"),
        one_case_study("protocol.snapshot_strains = [0.1]\n")}) {
    SCOPED_TRACE(text);
    const Keys relabelled = keys_of_study(text);
    EXPECT_EQ(relabelled.preparation, reference.preparation);
    EXPECT_EQ(relabelled.test, reference.test);
    EXPECT_EQ(relabelled.fit, reference.fit);
  }
}

TEST(StageGraph, ReorderingTheAxesRenamesTheCasesButKeepsEveryKey) {
  const std::string base = "[base]\ndensity = \"loose\"\n[matrix]\n";
  const StageGraph pressure_first =
      expand(parse_study_toml(base + "confining_pressure_kpa = [100, 300]\nbond_strength = [0, 20]\n", "a.toml"));
  const StageGraph bond_first =
      expand(parse_study_toml(base + "bond_strength = [20, 0]\nconfining_pressure_kpa = [300, 100]\n", "b.toml"));
  std::vector<std::string> a = keys_of(pressure_first), b = keys_of(bond_first);
  EXPECT_NE(pressure_first.nodes[1].label, bond_first.nodes[1].label);
  EXPECT_EQ(pressure_first.nodes.back().key, bond_first.nodes.back().key);  // the fit sorts its inputs
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  EXPECT_EQ(a, b);
}

TEST(StageGraph, FitKeyDependsOnTheOutputsAskedFor) {
  const Keys both = keys_of_study(one_case_study("[analysis]\noutputs = [\"peak\", \"critical_state\"]\n"));
  const Keys swapped = keys_of_study(one_case_study("[analysis]\noutputs = [\"critical_state\", \"peak\"]\n"));
  const Keys peak = keys_of_study(one_case_study("[analysis]\noutputs = [\"peak\"]\n"));
  EXPECT_EQ(both.fit, swapped.fit);
  EXPECT_NE(both.fit, peak.fit);
  // A peak-only study stops its shears after the peak (docs/early-stop.md): another test, on the
  // same prepared sample; told to run to the final strain, it is the same test as before.
  EXPECT_NE(both.test, peak.test);
  EXPECT_EQ(both.preparation, peak.preparation);
  const Keys peak_to_the_end =
      keys_of_study(one_case_study("fidelity.shear_stop = \"final_strain\"\n[analysis]\noutputs = [\"peak\"]\n"));
  EXPECT_EQ(both.test, peak_to_the_end.test);
}

TEST(StageGraph, APeakOnlyStudyGivesItsCasesTheEarlyStopAndACriticalStateStudyDoesNot) {
  const StageGraph peak_only = expand(parse_study_toml(one_case_study("[analysis]\noutputs = [\"peak\"]\n"), "p.toml"));
  const StageGraph both = expand(parse_study_toml(one_case_study(""), "b.toml"));
  const StageNode* early = peak_only.of_kind(NodeKind::triaxial_case).at(0);
  const StageNode* full = both.of_kind(NodeKind::triaxial_case).at(0);
  ASSERT_TRUE(early->description && full->description);
  EXPECT_EQ(early->description->fidelity.shear_stop, ShearStop::after_peak);
  EXPECT_EQ(full->description->fidelity.shear_stop, ShearStop::final_strain);
  EXPECT_NE(early->canonical_text.find("\nshear_stop=after_peak\n"), std::string::npos) << early->canonical_text;
  EXPECT_EQ(full->canonical_text.find("shear_stop"), std::string::npos) << full->canonical_text;
  EXPECT_TRUE(early->canonical_text.starts_with(full->canonical_text));

  // A hand-built definition that asks critical states of a case stopped after its peak is refused.
  StudyDefinition inconsistent = parse_study_toml(one_case_study(""), "b.toml");
  inconsistent.cases[0].description.fidelity.shear_stop = ShearStop::after_peak;
  EXPECT_THROW(expand(inconsistent), std::invalid_argument);
}

TEST(StageGraph, TheSameTestTwiceIsRefused) {
  StudyDefinition study = parse_study_toml(one_case_study(""), "probe.toml");
  study.cases.push_back(study.cases[0]);
  study.cases.back().name = "copy";
  EXPECT_THROW(expand(study), std::invalid_argument);
}

// FIPS 180-2, appendix B (SHA-256 examples), and the NIST two-block message.
TEST(Sha256, FipsVectors) {
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  EXPECT_EQ(
      sha256_hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqrlmnopqrs"
                 "mnopqrstnopqrstu"),
      "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

TEST(Sha256, IncrementalUpdatesMatchOneShot) {
  std::string message;
  for (int i = 0; i < 1000; ++i) message += static_cast<char>('a' + i % 26);
  const std::string whole = sha256_hex(message);
  for (const std::size_t chunk : {1u, 7u, 55u, 56u, 63u, 64u, 65u, 999u}) {
    Sha256 hash;
    for (std::size_t at = 0; at < message.size(); at += chunk) hash.update(std::string_view(message).substr(at, chunk));
    EXPECT_EQ(to_hex(hash.digest()), whole) << "chunks of " << chunk;
  }
  // Lengths around the padding boundary (55, 56 and 64 bytes need one or two final blocks).
  std::set<std::string> digests;
  for (std::size_t length = 50; length < 70; ++length) digests.insert(sha256_hex(std::string(length, 'x')));
  EXPECT_EQ(digests.size(), 20u);
}

TEST(ContentHash, NodeKeyHashesKindNewlineText) {
  EXPECT_EQ(node_key("case", "abc"), sha256_hex("case\nabc"));
  EXPECT_NE(node_key("case", "abc"), node_key("preparation", "abc"));
  EXPECT_TRUE(is_hex_key(node_key("fit", "")));
}

}  // namespace
}  // namespace triax
