#include "engine/protocol/case_description.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "engine/protocol/peak_confirmation.h"

namespace triax {

const char* to_string(DensityClass density) {
  return density == DensityClass::loose ? "loose" : "medium_dense";
}

const char* to_string(ShearStop stop) { return stop == ShearStop::final_strain ? "final_strain" : "after_peak"; }

double CaseDescription::damping_beta() const {
  return damping_fraction / (2.0 * std::numbers::pi * damping_frequency);
}

double CaseDescription::generation_cell_edge() const {
  const auto counts = psd.scaled_counts(fidelity.particle_count);
  double solid = 0.0;
  for (std::size_t k = 0; k < counts.size(); ++k) {
    const double d = psd.classes[k].diameter;
    solid += std::numbers::pi / 6.0 * d * d * d * static_cast<double>(counts[k]);
  }
  return std::cbrt(solid / initial_solid_fraction);
}

double CaseDescription::time_step() const {
  return fidelity.time_step_factor * material.rayleigh_time(0.5 * psd.min_diameter());
}

std::int64_t CaseDescription::shear_record_interval() const {
  return std::max<std::int64_t>(1, std::llround(shear_record_strain / (fidelity.shear_strain_rate * time_step())));
}

double CaseDescription::neighbour_skin() const { return kSkinPerMinDiameter * psd.min_diameter(); }

std::string CaseDescription::preparation_canonical_text() const {
  std::string text = fmt::format("model={}\n", kModelVersion);
  text += fmt::format("material.young_modulus={:.17g}\nmaterial.poisson_ratio={:.17g}\nmaterial.density={:.17g}\n",
                      material.young_modulus, material.poisson_ratio, material.density);
  for (const auto& c : psd.classes) text += fmt::format("psd={:.17g}:{}\n", c.diameter, c.count);
  text += fmt::format("density={}\ngeneration_friction={:.17g}\nshear_friction={:.17g}\nseed={}\n", to_string(density),
                      generation_friction, shear_friction, seed);
  text += fmt::format("initial_solid_fraction={:.17g}\nfirst_pressure={:.17g}\nbonding_pressure={:.17g}\n",
                      initial_solid_fraction, first_pressure, bonding_pressure);
  text += fmt::format("damping_fraction={:.17g}\ndamping_frequency={:.17g}\n", damping_fraction, damping_frequency);
  text += fmt::format("particle_count={}\ntime_step_factor={:.17g}\npreparation_inertial_number={:.17g}\n",
                      fidelity.particle_count, fidelity.time_step_factor, fidelity.preparation_inertial_number);
  text += fmt::format("first_compression_min_steps={}\nfirst_compression_max_steps={}\nequilibration_steps={}\n",
                      fidelity.first_compression_min_steps, fidelity.first_compression_max_steps,
                      fidelity.equilibration_steps);
  return text;
}

std::string CaseDescription::case_canonical_text() const {
  std::string text = preparation_canonical_text();
  text += fmt::format("bond_strength={:.17g}\nconfining_pressure={:.17g}\n", bond_strength, confining_pressure);
  text += fmt::format("shear_strain_rate={:.17g}\nfinal_axial_strain={:.17g}\nshear_record_strain={:.17g}\n",
                      fidelity.shear_strain_rate, fidelity.final_axial_strain, shear_record_strain);
  // Only the early stop adds a line, with the rule's numbers: a case run to its final strain keeps
  // the text (and the cache key) it had before the knob existed.
  if (fidelity.shear_stop == ShearStop::after_peak) {
    const PeakConfirmation& rule = kPeakConfirmation;
    text += fmt::format(
        "shear_stop=after_peak\npeak_drop={:.17g}\npeak_strain_window={:.17g}\npeak_rows={}\n"
        "peak_minimum_strain={:.17g}\n",
        rule.drop, rule.strain_window, rule.rows, rule.minimum_strain);
  }
  return text;
}

}  // namespace triax
