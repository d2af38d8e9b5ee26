#include "orchestrator/scheduling/cost_estimate.h"

#include <algorithm>
#include <array>
#include <map>

#include "engine/protocol/fidelity_presets.h"

namespace triax {
namespace {

StepRange operator*(const StepRange& steps, double seconds_per_step) {
  return {steps.low * seconds_per_step, steps.typical * seconds_per_step, steps.high * seconds_per_step};
}
StepRange& operator+=(StepRange& sum, const StepRange& more) {
  sum.low += more.low;
  sum.typical += more.typical;
  sum.high += more.high;
  return sum;
}

double particle_step_seconds(const CaseDescription& d, bool bonded, const EngineCost& cost) {
  const double base = bonded ? cost.bonded_seconds : cost.hertz_seconds;
  return d.fidelity.particle_count > 20000 ? base * cost.large_scene_factor : base;
}

// Measured by studies/fidelity.toml (docs/fidelity.md, `triax fit`, triax-model-5, paper's shear at
// c = 0.5): 8 tests × 3 seeds per preset against paper on the same seed.
constexpr std::array<FidelityErrorBand, 3> kMeasuredBands{{
    {"standard", 0.0661, 0.0837, 0.0114, 0.814, 6.73, 0.00488},
    {"fast", 0.135, 0.0757, 0.0202, 1.41, 14.9, 0.00800},
    {"draft", 0.709, 0.194, 0.0306, 2.47, 65.4, 0.0119},
}};
// Measured by studies/time-step.toml (docs/fidelity.md#the-time-step-factor, `triax fit`, triax-model-5):
// the seed scatter of the paper's samples sheared at c = 0.2 (8 cells × 3 seeds), and the difference
// of the paper preset's shear at c = 0.5 from c = 0.2 on the same samples.
constexpr std::array<FidelityErrorBand, 1> kPaperSeedScatter{
    {{"paper", 0.0283, 0.0206, 0.00427, 0.320, 6.14, 0.00169}}};
constexpr FidelityErrorBand kPaperShearStepError{"paper", 0.0104, 0.0174, 0.00321, 0.159, 3.09, 0.00101};

// The paper preset with one knob away from paper's, against paper on the same cells and seeds
// (docs/fidelity.md, `triax fit`, triax-model-5): the shear's c against c = 0.2 on the same samples
// (studies/time-step.toml), the strain rate and the sphere count against paper's shear at c = 0.5
// (studies/strain-rate.toml, studies/particle-count.toml).
struct PaperVariantBand {
  double shear_time_step_factor;  // c of the shear, 0: paper's
  double shear_strain_rate;       // 1/s, 0: paper's
  std::int64_t particle_count;    // 0: paper's
  bool against_c02;               // the band is the difference from the shear at c = 0.2, not from paper
  FidelityErrorBand band;
};
constexpr std::array<PaperVariantBand, 7> kPaperVariantBands{{
    {0.2, 0.0, 0, false, kPaperShearStepError},
    {0.3, 0.0, 0, true, {"paper", 0.00996, 0.0159, 0.00376, 0.203, 2.24, 0.00162}},
    {0.4, 0.0, 0, true, {"paper", 0.00827, 0.0163, 0.00421, 0.127, 3.02, 0.00140}},
    {0.0, 2e-4, 0, false, {"paper", 0.0185, 0.0172, 0.00608, 0.195, 2.99, 0.00218}},
    {0.0, 5e-4, 0, false, {"paper", 0.110, 0.0286, 0.0141, 0.415, 7.63, 0.00562}},
    {0.0, 0.0, 2000, false, {"paper", 0.0427, 0.0670, 0.00674, 0.656, 10.3, 0.00309}},
    {0.0, 0.0, 1000, false, {"paper", 0.572, 0.0725, 0.0168, 4.12, 207.0, 0.00779}},
}};

}  // namespace

AccuracyBand accuracy_band(const Fidelity& f) {
  AccuracyBand out;
  out.label = f.preset;
  if (f.preset != "paper") {
    out.band = measured_error_band(f.preset);
    out.kind = out.band ? AccuracyBand::Kind::measured : AccuracyBand::Kind::unmeasured;
    return out;
  }
  const Fidelity paper;
  const double shear_c = f.shear_time_step_factor > 0.0 ? f.shear_time_step_factor : f.time_step_factor;
  const bool other_knobs = f.time_step_factor != paper.time_step_factor ||
                           f.final_axial_strain != paper.final_axial_strain ||
                           f.preparation_inertial_number != paper.preparation_inertial_number ||
                           f.first_compression_min_steps != paper.first_compression_min_steps ||
                           f.first_compression_max_steps != paper.first_compression_max_steps ||
                           f.equilibration_steps != paper.equilibration_steps || f.shear_stop != paper.shear_stop;
  PaperDepartures departures;
  if (shear_c != paper.shear_time_step_factor) departures.shear_time_step_factor = shear_c;
  if (f.shear_strain_rate != paper.shear_strain_rate) departures.shear_strain_rate = f.shear_strain_rate;
  if (f.particle_count != paper.particle_count) departures.particle_count = f.particle_count;
  out.label = paper_variant_name(departures) + (other_knobs ? ", other knobs" : "");
  if (departures.count() == 0 && !other_knobs) {
    out.kind = AccuracyBand::Kind::paper;
    out.band = paper_seed_scatter();
    return out;
  }
  if (departures.count() != 1 || other_knobs) return out;
  for (const PaperVariantBand& v : kPaperVariantBands) {
    const bool matches = (v.shear_time_step_factor > 0.0 && v.shear_time_step_factor == shear_c) ||
                         (v.shear_strain_rate > 0.0 && v.shear_strain_rate == f.shear_strain_rate) ||
                         (v.particle_count > 0 && v.particle_count == f.particle_count);
    if (!matches) continue;
    out.kind = AccuracyBand::Kind::measured;
    out.band = &v.band;
    out.against_c02 = v.against_c02;
    return out;
  }
  return out;
}

const FidelityErrorBand* measured_error_band(std::string_view preset) {
  for (const FidelityErrorBand& band : kMeasuredBands)
    if (band.preset == preset) return &band;
  return nullptr;
}

const FidelityErrorBand* paper_seed_scatter() { return kPaperSeedScatter.empty() ? nullptr : kPaperSeedScatter.data(); }

const FidelityErrorBand& paper_shear_step_error() { return kPaperShearStepError; }

StepRange preparation_steps(const CaseDescription& d) {
  // Stage 2 (to the first pressure) runs between its floor and its budget, stage 3 and the
  // bonding-pressure hold a few windows each, the friction trim a few more. The samples prepared
  // to the paper's targets (studies/time-step.toml, 3 seeds, triax-model-5) took 2.2e5 (loose:
  // 2.15–2.40e5) and 4.2e5 (medium dense: 3.8–4.4e5) of the 1.04e6 steps between floor and budget.
  const auto& f = d.fidelity;
  const double windows = 4.0 * static_cast<double>(f.equilibration_steps);
  const double low = static_cast<double>(f.first_compression_min_steps) + windows;
  const double high = static_cast<double>(f.first_compression_max_steps) + 4.0 * windows;
  const double typical = low + (d.density == DensityClass::loose ? 0.18 : 0.37) * (high - low);
  return {low, typical, high};
}

StepRange case_steps(const CaseDescription& d) {
  const double shear = d.fidelity.final_axial_strain / (d.fidelity.shear_strain_rate * d.shear_time_step());
  // Bonding and compression to σc: 2–9 steadiness windows measured at paper fidelity.
  const double window = static_cast<double>(d.fidelity.equilibration_steps);
  return {shear + 2.0 * window, shear + 5.0 * window, shear + 12.0 * window};
}

StudyEstimate estimate_study(const StageGraph& graph, const std::set<std::string>& done_keys, int threads,
                             const EngineCost& cost) {
  StudyEstimate out;
  out.threads = std::max(1, threads);
  std::map<std::string, StepRange> chain;  // the longest path in core-seconds up to and including a node
  StepRange longest;
  for (const StageNode& node : graph.nodes) {
    if (node.kind == NodeKind::analysis || !node.description) continue;
    NodeEstimate estimate;
    estimate.label = node.label;
    estimate.key = node.key;
    estimate.kind = node.kind;
    estimate.cached = done_keys.count(node.key) > 0;
    estimate.particles = node.description->fidelity.particle_count;
    const bool preparation = node.kind == NodeKind::preparation;
    estimate.steps = preparation ? preparation_steps(*node.description) : case_steps(*node.description);
    const bool bonded = !preparation && node.description->bond_strength > 0.0;
    const double per_step =
        static_cast<double>(estimate.particles) * particle_step_seconds(*node.description, bonded, cost);
    estimate.core_seconds = estimate.cached ? StepRange{} : estimate.steps * per_step;
    StepRange path = estimate.core_seconds;
    for (const std::string& dependency : node.depends_on) {
      if (const auto before = chain.find(dependency); before != chain.end()) path += before->second;
    }
    chain[node.key] = path;
    longest = {std::max(longest.low, path.low), std::max(longest.typical, path.typical),
               std::max(longest.high, path.high)};
    out.core_seconds += estimate.core_seconds;
    out.cached += estimate.cached ? 1 : 0;
    out.nodes.push_back(estimate);
  }
  const double t = out.threads;
  out.wall_seconds = {std::max(out.core_seconds.low / t, longest.low),
                      std::max(out.core_seconds.typical / t, longest.typical),
                      std::max(out.core_seconds.high / t, longest.high)};
  return out;
}

}  // namespace triax
