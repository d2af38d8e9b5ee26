#pragma once
// The kinds of node of a study's stage graph, one name each for the graph, the scheduler and the
// store (docs/database.md).
namespace triax {

enum class NodeKind {
  preparation,    ///< docs/model.md#protocol, generation to bonding up to the bonding moment: one sample for many cases
  triaxial_case,  ///< one triaxial test from its prepared sample to the end of the shear
  analysis,       ///< the analysis of docs/model.md#analysis over every case of the study (`triax fit`)
};

/// "preparation", "case", "fit": the kind as it enters a node's key (node_key). The analysis node
/// keeps the tag "fit" it was first keyed with, so that its keys, and every study's cache, stay.
const char* to_string(NodeKind kind);

/// "preparation", "case", "analysis": the text stored in nodes.kind (docs/database.md).
const char* stored_text(NodeKind kind);

}  // namespace triax
