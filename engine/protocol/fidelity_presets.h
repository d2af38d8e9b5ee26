#pragma once
// Named sets of the speed-against-accuracy knobs (docs/model.md#speed-and-accuracy). "paper" is the published
// protocol; the others trade accuracy for time, by amounts measured with studies/fidelity.toml
// (docs/fidelity.md).
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "engine/protocol/case_description.h"

namespace triax {

/// The preset names, from the most to the least faithful.
inline constexpr std::array<std::string_view, 4> kFidelityPresetNames{"paper", "standard", "fast", "draft"};

/// The knobs of preset `name` (one of kFidelityPresetNames); throws std::invalid_argument naming
/// the allowed presets otherwise.
Fidelity fidelity_preset(std::string_view name);

/// The knobs by which a paper-preset case departs from a paper-preset reference, each set only
/// where it differs: what names the paper preset's variants in the fidelity trade and the estimate.
struct PaperDepartures {
  std::optional<double> shear_time_step_factor;  ///< c of the shear, dimensionless
  std::optional<double> shear_strain_rate;       ///< 1/s
  std::optional<std::int64_t> particle_count;    ///< spheres
  [[nodiscard]] int count() const {
    return shear_time_step_factor.has_value() + shear_strain_rate.has_value() + particle_count.has_value();
  }
};
/// "paper", then ", shear c = C", ", strain rate R/s", ", N spheres" for each departure, in that
/// order (docs/fidelity.md).
std::string paper_variant_name(const PaperDepartures& departures);

}  // namespace triax
