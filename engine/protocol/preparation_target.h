#pragma once
// Preparing a sample to a target void ratio and bond count (docs/preparation.md): the friction
// trim at the bonding pressure, its rule, the tolerances, and what the preparation found.
#include <cstdint>
#include <string>

#include "engine/protocol/case_description.h"

namespace triax {

/// Absolute tolerance on the prepared void ratio against the trim's aim, dimensionless, for a
/// sample of kTolerancesParticleCount spheres or more.
inline constexpr double kVoidRatioTolerance = 0.005;
/// Relative tolerance on the bond count (touching pairs of the prepared sample) against its target,
/// for a sample of kTolerancesParticleCount spheres or more.
inline constexpr double kBondTolerance = 0.03;
/// The sphere count the tolerances are set for (the paper's). Between seeds, a sample's e and its
/// relative bond count scatter as 1/√N, so a smaller sample's tolerances widen by
/// √(kTolerancesParticleCount / N) (docs/preparation.md#the-procedure).
inline constexpr double kTolerancesParticleCount = 5206;
/// The tolerances of `description`'s sphere count: kVoidRatioTolerance, kBondTolerance, widened
/// below kTolerancesParticleCount.
double void_ratio_tolerance(const CaseDescription& description);
double bond_tolerance(const CaseDescription& description);
/// The trim gives up below this Coulomb coefficient: a near-frictionless packing is the densest
/// the trim makes.
inline constexpr double kTrimFrictionFloor = 1e-3;

/// The friction trim (docs/preparation.md#the-friction-trim): at the bonding pressure, every
/// `interval_steps` steps μ ← μ·(1 − min(5%, max(0.2%, 10·(e − e*)))) until e ≤ e*; then μ is set
/// back to the generation friction and the sample re-equilibrated.
struct TrimPlan {
  bool active = false;
  double void_ratio = 0.0;          ///< e*, the aim, dimensionless
  std::int64_t interval_steps = 0;  ///< steps between friction updates
  std::int64_t max_steps = 0;       ///< steps the trim may take in all before the target is out of reach
};

/// The trim of `description`: active when it has a void-ratio target.
TrimPlan plan_trim(const CaseDescription& description);

/// The next friction of the trim at void ratio `void_ratio` against the aim `aim`.
double next_trim_friction(double friction, double void_ratio, double aim);

/// What a preparation found: its knob values and the state it reached. Plain data (saved in the
/// prepared sample and in checkpoints).
struct PreparationResult {
  double generation_friction = 0.0;  ///< μ of stages 2–3, dimensionless
  double gas_velocity = 0.0;         ///< of the gas, m/s
  double trim_friction = 0.0;        ///< the lowest μ of the trim (= generation_friction without one)
  double void_ratio = 0.0;           ///< e of the prepared sample at the bonding pressure
  std::int64_t contacts = 0;         ///< its touching pairs: the bonds a cemented case forms
  std::int64_t steps = 0;            ///< time steps of the preparation (stages 2–3 with the trim)
  std::int64_t trim_steps = 0;       ///< of which the trim's
};

/// The reason the prepared sample misses a target of `description`, or "" when it meets them.
std::string target_miss(const CaseDescription& description, const PreparationResult& result);

/// One line of what the preparation found: e, contacts, the knob values and the cost.
std::string describe(const PreparationResult& result);

}  // namespace triax
