#pragma once
// Named sets of the speed-against-accuracy knobs (docs/model.md#speed-and-accuracy). "paper" is the published
// protocol; the others trade accuracy for time, by amounts measured with studies/fidelity.toml
// (docs/fidelity.md).
#include <array>
#include <string_view>

#include "engine/protocol/case_description.h"

namespace triax {

/// The preset names, from the most to the least faithful.
inline constexpr std::array<std::string_view, 4> kFidelityPresetNames{"paper", "standard", "fast", "draft"};

/// The knobs of preset `name` (one of kFidelityPresetNames); throws std::invalid_argument naming
/// the allowed presets otherwise.
Fidelity fidelity_preset(std::string_view name);

}  // namespace triax
