#include "engine/protocol/fidelity_presets.h"

#include <stdexcept>
#include <string>

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace triax {
namespace {

struct PresetKnobs {
  std::string_view name;
  std::int64_t particle_count;
  double shear_strain_rate;  // 1/s
  double time_step_factor;   // c, dimensionless
  std::int64_t first_compression_min_steps;
  std::int64_t first_compression_max_steps;
  std::int64_t equilibration_steps;
};

// "paper" is struct Fidelity's defaults. Their measured cost and error against paper fidelity:
// docs/fidelity.md (studies/fidelity.toml).
constexpr std::array<PresetKnobs, 3> kReducedPresets{{
    {"standard", 2000, 2e-4, 0.2, 10000, 400000, 3000},
    {"fast", 1000, 5e-4, 0.25, 5000, 200000, 2000},
    {"draft", 500, 1e-3, 0.3, 2000, 100000, 1000},
}};

}  // namespace

Fidelity fidelity_preset(std::string_view name) {
  Fidelity fidelity;
  if (name == "paper") return fidelity;
  for (const PresetKnobs& knobs : kReducedPresets) {
    if (knobs.name != name) continue;
    fidelity.preset = std::string(knobs.name);
    fidelity.particle_count = knobs.particle_count;
    fidelity.shear_strain_rate = knobs.shear_strain_rate;
    fidelity.time_step_factor = knobs.time_step_factor;
    fidelity.shear_time_step_factor = 0.0;  // the shear at the preset's own c, as the preset was measured
    fidelity.first_compression_min_steps = knobs.first_compression_min_steps;
    fidelity.first_compression_max_steps = knobs.first_compression_max_steps;
    fidelity.equilibration_steps = knobs.equilibration_steps;
    return fidelity;
  }
  throw std::invalid_argument(fmt::format("unknown fidelity preset \"{}\"; the presets are \"{}\"", name,
                                          fmt::join(kFidelityPresetNames, "\", \"")));
}

std::string paper_variant_name(const PaperDepartures& d) {
  std::string name = "paper";
  if (d.shear_time_step_factor) name += fmt::format(", shear c = {:g}", *d.shear_time_step_factor);
  if (d.shear_strain_rate) name += fmt::format(", strain rate {:g}/s", *d.shear_strain_rate);
  if (d.particle_count) name += fmt::format(", {} spheres", *d.particle_count);
  return name;
}

}  // namespace triax
