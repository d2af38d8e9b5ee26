#pragma once
// The work of a study as a graph of stages, each keyed by the hash of what it computes
// (docs/conventions.md, "describe, then run"): one preparation per distinct prepared sample (docs/model.md#protocol,
// generation to bonding do not depend on Γ or σc), one case per triaxial test, one analysis over all cases.
// Keys are stable across runs and processes; names and labels never enter them.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/protocol/case_description.h"
#include "orchestrator/study/node_kind.h"
#include "orchestrator/study/study_file.h"

namespace triax {

struct StageNode {
  std::string key;  ///< node_key(to_string(kind), canonical_text): 64 hex digits (case_key() for a case)
  NodeKind kind = NodeKind::triaxial_case;
  std::string label;                    ///< for people (e.g. "loose-p300-G20"); not part of the key
  std::string canonical_text;           ///< everything the stage's result depends on
  std::vector<std::string> depends_on;  ///< keys of the nodes whose results it reads
  /// Case nodes: the test. Preparation nodes: the first case that uses the sample (only its
  /// preparation fields matter). The analysis node: none.
  std::optional<CaseDescription> description;
};

struct StageGraph {
  /// Every node after the nodes it depends on: preparations, then cases in study order, then
  /// the fit.
  std::vector<StageNode> nodes;

  /// The node of `key`, or nullptr.
  [[nodiscard]] const StageNode* find(std::string_view key) const;
  [[nodiscard]] std::vector<const StageNode*> of_kind(NodeKind kind) const;
};

/// The stages of `study`. Throws std::invalid_argument when two cases are the same test, or when
/// the analysis asks for critical states of a case whose shear stops after the peak
/// (parse_study_toml refuses such studies, so only a hand-built definition can have them).
StageGraph expand(const StudyDefinition& study);

/// Canonical text of the fit over cases of keys `case_keys` (any order), asked for `outputs`,
/// with the laboratory peaks of hash `lab_peaks_sha256` (empty: none).
std::string fit_canonical_text(std::vector<std::string> case_keys, const std::vector<AnalysisOutput>& outputs,
                               std::string_view lab_peaks_sha256);

}  // namespace triax
