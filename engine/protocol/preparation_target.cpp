#include "engine/protocol/preparation_target.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

namespace triax {

TrimPlan plan_trim(const CaseDescription& d) {
  TrimPlan plan;
  if (!d.has_void_ratio_target()) return plan;
  plan.active = true;
  plan.void_ratio = d.trim_void_ratio();
  // 2000 steps at paper fidelity's 5000-step window: 0.4 windows.
  plan.interval_steps = std::max<std::int64_t>(1, d.fidelity.equilibration_steps * 2 / 5);
  plan.max_steps = d.fidelity.first_compression_max_steps;
  return plan;
}

double next_trim_friction(double friction, double void_ratio, double aim) {
  const double cut = std::min(0.05, std::max(0.002, 10.0 * (void_ratio - aim)));
  return friction * (1.0 - cut);
}

namespace {

double tolerance_widening(const CaseDescription& d) {
  const double spheres = static_cast<double>(d.fidelity.particle_count);
  return spheres > 0.0 && spheres < kTolerancesParticleCount ? std::sqrt(kTolerancesParticleCount / spheres) : 1.0;
}

}  // namespace

double void_ratio_tolerance(const CaseDescription& d) { return kVoidRatioTolerance * tolerance_widening(d); }
double bond_tolerance(const CaseDescription& d) { return kBondTolerance * tolerance_widening(d); }

namespace {

bool misses_void_ratio(const CaseDescription& d, const PreparationResult& r) {
  return d.has_void_ratio_target() && std::abs(r.void_ratio - d.trim_void_ratio()) > void_ratio_tolerance(d);
}
bool misses_bonds(const CaseDescription& d, const PreparationResult& r) {
  return d.target_bonds > 0 && std::abs(static_cast<double>(r.contacts - d.target_bonds)) >
                                   bond_tolerance(d) * static_cast<double>(d.target_bonds);
}

}  // namespace

std::string target_miss(const CaseDescription& d, const PreparationResult& r) {
  std::string miss;
  if (misses_void_ratio(d, r)) {
    miss += fmt::format(
        "the prepared void ratio {:.4f} at {:g} kPa misses the aim e* = {:.4f} (target {:.4f} at the start of shear "
        "+ offset {:.4f}) by more than {:.4g}",
        r.void_ratio, d.bonding_pressure / 1e3, d.trim_void_ratio(), d.target_void_ratio, d.target_void_ratio_offset,
        void_ratio_tolerance(d));
    if (r.void_ratio < d.trim_void_ratio())
      miss += fmt::format(
          ": the sample prepared at generation friction {:g} and gas velocity {:g} m/s is denser than "
          "the aim before any trim, and the trim only densifies (raise protocol.generation_friction "
          "or protocol.gas_velocity)",
          r.generation_friction, r.gas_velocity);
  }
  if (misses_bonds(d, r)) {
    if (!miss.empty()) miss += "; and ";
    miss += fmt::format(
        "the prepared sample has {} touching pairs (the bonds a cemented case forms), {:+.1f}% off the target {} "
        "(tolerance ±{:.3g}%), at generation friction {:g} and gas velocity {:g} m/s (once trimmed, a lower "
        "generation friction — the untrimmed sample still looser than the aim — or more agitation gives fewer; "
        "docs/preparation.md#the-bond-count)",
        r.contacts, 100.0 * static_cast<double>(r.contacts - d.target_bonds) / static_cast<double>(d.target_bonds),
        d.target_bonds, 100.0 * bond_tolerance(d), r.generation_friction, r.gas_velocity);
  }
  return miss;
}

std::string describe(const PreparationResult& r) {
  return fmt::format(
      "prepared e = {:.4f}, {} touching pairs (bonds of a cemented case); generation friction {:g}, gas velocity {:g} "
      "m/s, trim down to μ = {:.4g} in {} steps; {} steps in all",
      r.void_ratio, r.contacts, r.generation_friction, r.gas_velocity, r.trim_friction, r.trim_steps, r.steps);
}

}  // namespace triax
