#pragma once
// What a study will cost before it runs (docs/cost-estimate.md): time steps per node from the
// case's own knobs (the shear's steps are exact: εa_final / (ε̇ Δt); the servo-controlled stages
// are bounded by their step budgets), times particles, times the engine's measured cost of a
// particle-step for the node's contact law; then the wall time on T threads from the graph.
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "orchestrator/study/stage_graph.h"

namespace triax {

/// The engine's cost of one particle-step on one core, s, for the law a stage runs (measured with
/// `triax bench` on the development machine; docs/performance.md).
struct EngineCost {
  double hertz_seconds = 25e-9;     ///< Hertz–Mindlin scene, ~5000 spheres
  double bonded_seconds = 34e-9;    ///< bonded (JKR) scene, ~5000 spheres
  double large_scene_factor = 1.6;  ///< × beyond ~20 000 spheres (caches), measured on a 41 648-sphere tiling
};

/// A range of time steps: the servo-controlled stages stop when steady, between a floor and a budget.
struct StepRange {
  double low = 0.0;
  double typical = 0.0;
  double high = 0.0;
};

struct NodeEstimate {
  std::string key;  ///< the node's content key
  std::string label;
  NodeKind kind = NodeKind::triaxial_case;
  bool cached = false;  ///< already done in the database: costs nothing
  std::int64_t particles = 0;
  StepRange steps;
  StepRange core_seconds;
};

struct StudyEstimate {
  std::vector<NodeEstimate> nodes;
  StepRange core_seconds;  ///< over the nodes still to run
  StepRange wall_seconds;  ///< on `threads` cores: max(core time / threads, the longest chain)
  int threads = 1;
  int cached = 0;
};

/// The error of a fidelity preset against paper fidelity as measured by studies/fidelity.toml
/// (docs/fidelity.md): typical (RMS over the matrix) differences, beside the seed-to-seed scatter
/// at paper fidelity.
struct FidelityErrorBand {
  std::string_view preset;
  double peak_q_relative;      ///< RMS of (q_peak − q_peak,paper) / q_peak,paper over the matrix
  double peak_strain;          ///< RMS difference of εa at the peak
  double critical_void_ratio;  ///< RMS difference of the critical e
  double phi_deg;              ///< difference of the density-averaged φ', degrees (max over densities)
  double c_prime_kpa;          ///< RMS difference of c', kPa
  double lambda;               ///< RMS difference of the pooled CSL slope λ
};
/// The measured band of `preset`, or nullptr when it was not measured.
const FidelityErrorBand* measured_error_band(std::string_view preset);
/// The seed-to-seed scatter at paper fidelity, the yardstick of the bands (same fields; the
/// preset is "paper"), or nullptr when it was not measured.
const FidelityErrorBand* paper_seed_scatter();
/// The difference of the paper preset's shear at its own c from c = 0.2 on the same samples.
const FidelityErrorBand& paper_shear_step_error();

/// What the estimate can say of the accuracy of a case with knobs `fidelity`.
struct AccuracyBand {
  /// "paper"; "paper, strain rate 0.0002/s", "paper, 2000 spheres", "paper, shear c = 0.3" for a
  /// paper-preset case with that one knob away from paper's (and ", …" for several); else the preset.
  std::string label;
  enum class Kind {
    paper,       ///< paper fidelity itself: `band` is the seed scatter (nullptr if not measured)
    measured,    ///< `band` is the measured difference from paper fidelity
    unmeasured,  ///< no measurement of this variant or preset; `band` is nullptr
  } kind = Kind::unmeasured;
  const FidelityErrorBand* band = nullptr;
  /// `band` is the difference from the paper preset's shear at c = 0.2 on the same samples (the
  /// time-step study's reference), not from paper fidelity.
  bool against_c02 = false;
};
/// The band of `fidelity` (docs/fidelity.md): a reduced preset's from studies/fidelity.toml; a
/// paper-preset variant's from studies/time-step.toml, strain-rate.toml or particle-count.toml
/// when only its shear c, its strain rate or its sphere count departs from paper's and to a value
/// measured there. Any other departure of a paper-preset case (another knob, two knobs, other
/// values) is unmeasured.
AccuracyBand accuracy_band(const Fidelity& fidelity);

/// Steps of a preparation (docs/model.md#protocol, generation to compression to bonding) of `description`.
StepRange preparation_steps(const CaseDescription& description);
/// Steps of a case from its prepared sample (bonding, compression to σc, shear).
StepRange case_steps(const CaseDescription& description);

/// The estimate of `graph` on `threads` cores, the nodes of `done_keys` being cached.
StudyEstimate estimate_study(const StageGraph& graph, const std::set<std::string>& done_keys, int threads,
                             const EngineCost& cost = {});

}  // namespace triax
