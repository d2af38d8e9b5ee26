#include "orchestrator/study/stage_graph.h"

#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "engine/core/content_hash.h"

namespace triax {
namespace {

/// The label of a prepared sample: the axis values its cases share (e.g. "loose-s2"), since the
/// values that vary among them (Γ, σc) are exactly those the preparation does not depend on.
std::string preparation_label(const StudyDefinition& study, const std::vector<std::size_t>& case_indices) {
  const StudyCase& first = study.cases[case_indices.front()];
  std::vector<std::string> parts;
  for (std::size_t a = 0; a < first.axis_values.size(); ++a) {
    const bool shared = std::all_of(case_indices.begin(), case_indices.end(), [&](std::size_t c) {
      return study.cases[c].axis_values[a].value == first.axis_values[a].value;
    });
    if (!shared) continue;
    parts.push_back(first.axis_values[a].name_part);
  }
  return parts.empty() ? "preparation" : fmt::format("{}", fmt::join(parts, "-"));
}

}  // namespace

const char* stored_text(NodeKind kind) {
  switch (kind) {
    case NodeKind::preparation:
      return "preparation";
    case NodeKind::triaxial_case:
      return "case";
    case NodeKind::analysis:
      return "analysis";
  }
  return "?";
}

const char* to_string(NodeKind kind) {
  switch (kind) {
    case NodeKind::preparation:
      return "preparation";
    case NodeKind::triaxial_case:
      return "case";
    case NodeKind::analysis:
      return "fit";
  }
  return "?";
}

const StageNode* StageGraph::find(std::string_view key) const {
  const auto found = std::find_if(nodes.begin(), nodes.end(), [&](const StageNode& node) { return node.key == key; });
  return found == nodes.end() ? nullptr : &*found;
}

std::vector<const StageNode*> StageGraph::of_kind(NodeKind kind) const {
  std::vector<const StageNode*> found;
  for (const StageNode& node : nodes)
    if (node.kind == kind) found.push_back(&node);
  return found;
}

std::string fit_canonical_text(std::vector<std::string> case_keys, const std::vector<AnalysisOutput>& outputs,
                               std::string_view lab_peaks_sha256) {
  std::sort(case_keys.begin(), case_keys.end());
  std::set<AnalysisOutput> distinct_outputs(outputs.begin(), outputs.end());
  std::vector<std::string> output_names;
  for (const AnalysisOutput output : distinct_outputs) output_names.emplace_back(to_string(output));
  std::string text = fmt::format("model={}\noutputs={}\nlab_peaks_sha256={}\n", kModelVersion,
                                 fmt::join(output_names, ","), lab_peaks_sha256.empty() ? "none" : lab_peaks_sha256);
  for (const std::string& key : case_keys) text += fmt::format("case={}\n", key);
  return text;
}

StageGraph expand(const StudyDefinition& study) {
  // A critical state needs the end of the shear (docs/early-stop.md); parse_study_toml refuses
  // such studies with the file position, so only a hand-built definition gets here.
  const auto& outputs = study.analysis.outputs;
  if (std::find(outputs.begin(), outputs.end(), AnalysisOutput::critical_state) != outputs.end())
    for (const StudyCase& study_case : study.cases)
      if (study_case.description.fidelity.shear_stop == ShearStop::after_peak)
        throw std::invalid_argument(
            fmt::format("study {}: case {} stops its shear after the peak, but the analysis asks for critical states",
                        study.name, study_case.name));
  StageGraph graph;
  // Preparations first, in the order of the first case using each.
  std::map<std::string, std::size_t> preparation_of_text;  // canonical text → index in `preparations`
  std::vector<std::vector<std::size_t>> cases_of_preparation;
  std::vector<std::size_t> preparation_of_case;
  for (std::size_t c = 0; c < study.cases.size(); ++c) {
    const auto [found, inserted] =
        preparation_of_text.emplace(preparation_key_text(study.cases[c].description), cases_of_preparation.size());
    if (inserted) cases_of_preparation.emplace_back();
    cases_of_preparation[found->second].push_back(c);
    preparation_of_case.push_back(found->second);
  }
  std::vector<std::string> preparation_keys(cases_of_preparation.size());
  std::map<std::string, int> label_uses;
  for (std::size_t p = 0; p < cases_of_preparation.size(); ++p) {
    const CaseDescription& description = study.cases[cases_of_preparation[p].front()].description;
    StageNode node;
    node.kind = NodeKind::preparation;
    node.canonical_text = preparation_key_text(description);
    node.key = preparation_key(description);
    node.label = preparation_label(study, cases_of_preparation[p]);
    if (const int uses = ++label_uses[node.label]; uses > 1) node.label += fmt::format("-{}", uses);
    node.description = description;
    preparation_keys[p] = node.key;
    graph.nodes.push_back(std::move(node));
  }

  std::map<std::string, std::string> case_of_key;  // key → case name, to refuse the same test twice
  std::vector<std::string> case_keys;
  for (std::size_t c = 0; c < study.cases.size(); ++c) {
    const StudyCase& study_case = study.cases[c];
    StageNode node;
    node.kind = NodeKind::triaxial_case;
    node.canonical_text = case_key_text(study_case.description);
    node.key = case_key(study_case.description);
    node.label = study_case.name;
    node.depends_on = {preparation_keys[preparation_of_case[c]]};
    node.description = study_case.description;
    if (const auto [found, inserted] = case_of_key.emplace(node.key, study_case.name); !inserted)
      throw std::invalid_argument(fmt::format("study {}: cases {} and {} are the same test (equal canonical texts)",
                                              study.name, found->second, study_case.name));
    case_keys.push_back(node.key);
    graph.nodes.push_back(std::move(node));
  }

  StageNode fit;
  fit.kind = NodeKind::analysis;
  fit.canonical_text = fit_canonical_text(case_keys, study.analysis.outputs, study.analysis.lab_peaks_sha256);
  fit.key = node_key(to_string(fit.kind), fit.canonical_text);
  fit.label = fmt::format("{}-fit", study.name);
  fit.depends_on = case_keys;
  graph.nodes.push_back(std::move(fit));
  return graph;
}

}  // namespace triax
