#include "engine/protocol/case_description.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "engine/core/content_hash.h"
#include "engine/protocol/peak_confirmation.h"

namespace triax {

const char* to_string(DensityClass density) { return density == DensityClass::loose ? "loose" : "medium_dense"; }

const char* to_string(ShearStop stop) { return stop == ShearStop::final_strain ? "final_strain" : "after_peak"; }

double CaseDescription::damping_beta() const { return damping_fraction / (2.0 * std::numbers::pi * damping_frequency); }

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

double CaseDescription::shear_time_step() const {
  const double factor =
      fidelity.shear_time_step_factor > 0.0 ? fidelity.shear_time_step_factor : fidelity.time_step_factor;
  return factor * material.rayleigh_time(0.5 * psd.min_diameter());
}

std::int64_t CaseDescription::shear_record_interval() const {
  return std::max<std::int64_t>(1,
                                std::llround(shear_record_strain / (fidelity.shear_strain_rate * shear_time_step())));
}

double CaseDescription::neighbour_skin() const { return kSkinPerMinDiameter * psd.min_diameter(); }

// The key texts name every field of the description through structured bindings: a field added
// to CaseDescription, Fidelity, Material or SizeClass does not compile here until it is either
// written into a key text or marked as not part of the physics (a `[[maybe_unused]]` binding
// below, with the reason).
std::string preparation_key_text(const CaseDescription& d) {
  [[maybe_unused]] const auto& [name,  // a label, not physics
                                material, psd, density, generation_friction, shear_friction,
                                bond_strength,       // case_key_text: the preparation does not depend on Γ
                                confining_pressure,  // case_key_text: nor on σc
                                seed, initial_solid_fraction, first_pressure, bonding_pressure, damping_fraction,
                                damping_frequency, preparation_rotation, gas_velocity, target_void_ratio, target_bonds,
                                target_void_ratio_offset,
                                bonded_sliding_limit,  // case_key_text: the preparation has no bonds
                                fidelity,
                                snapshot_strains,     // outputs only: what is saved, not what is computed
                                record_interval,      // outputs only: rows of the isotropic stages
                                shear_record_strain,  // case_key_text
                                packing_file,         // where it is, not physics: its hash is
                                packing_sha256] = d;
  [[maybe_unused]] const auto& [preset,  // a label: the knobs below are what the preset set
                                particle_count, time_step_factor,
                                shear_time_step_factor,  // case_key_text
                                shear_strain_rate,       // case_key_text
                                final_axial_strain,      // case_key_text
                                preparation_inertial_number, first_compression_min_steps, first_compression_max_steps,
                                equilibration_steps,
                                shear_stop] = fidelity;  // case_key_text
  const auto& [young_modulus, poisson_ratio, material_density] = material;
  std::string text = fmt::format("model={}\n", kModelVersion);
  text += fmt::format("material.young_modulus={:.17g}\nmaterial.poisson_ratio={:.17g}\nmaterial.density={:.17g}\n",
                      young_modulus, poisson_ratio, material_density);
  for (const auto& [diameter, count] : psd.classes) text += fmt::format("psd={:.17g}:{}\n", diameter, count);
  text += fmt::format("density={}\ngeneration_friction={:.17g}\nshear_friction={:.17g}\nseed={}\n", to_string(density),
                      generation_friction, shear_friction, seed);
  text += fmt::format("initial_solid_fraction={:.17g}\nfirst_pressure={:.17g}\nbonding_pressure={:.17g}\n",
                      initial_solid_fraction, first_pressure, bonding_pressure);
  text += fmt::format("damping_fraction={:.17g}\ndamping_frequency={:.17g}\n", damping_fraction, damping_frequency);
  text += fmt::format("gas_velocity={:.17g}\n", gas_velocity);
  if (target_void_ratio > 0.0)
    text += fmt::format("target_void_ratio={:.17g}\ntarget_void_ratio_offset={:.17g}\n", target_void_ratio,
                        target_void_ratio_offset);
  if (target_bonds > 0) text += fmt::format("target_bonds={}\n", target_bonds);
  text += fmt::format("particle_count={}\ntime_step_factor={:.17g}\npreparation_inertial_number={:.17g}\n",
                      particle_count, time_step_factor, preparation_inertial_number);
  text += fmt::format("first_compression_min_steps={}\nfirst_compression_max_steps={}\nequilibration_steps={}\n",
                      first_compression_min_steps, first_compression_max_steps, equilibration_steps);
  // Only rotating preparations add a line: the keys of the others are those of before the option.
  if (preparation_rotation) text += "preparation_rotation=true\n";
  // Only a given packing adds a line (the same bytes, the same prepared sample, wherever the file is).
  if (!packing_sha256.empty()) text += fmt::format("packing_file_sha256={}\n", packing_sha256);
  return text;
}

std::string case_key_text(const CaseDescription& d) {
  std::string text = preparation_key_text(d);
  text += fmt::format("bond_strength={:.17g}\nconfining_pressure={:.17g}\n", d.bond_strength, d.confining_pressure);
  text += fmt::format("bonded_sliding_limit={}\n", to_string(d.bonded_sliding_limit));
  // Only a shear of its own Δt adds a line: a case sheared at the preparation's c keeps the text
  // (and the cache key) it had before the knob existed.
  const double shear_factor = d.fidelity.shear_time_step_factor;
  if (shear_factor > 0.0 && shear_factor != d.fidelity.time_step_factor)
    text += fmt::format("shear_time_step_factor={:.17g}\n", shear_factor);
  text += fmt::format("shear_strain_rate={:.17g}\nfinal_axial_strain={:.17g}\nshear_record_strain={:.17g}\n",
                      d.fidelity.shear_strain_rate, d.fidelity.final_axial_strain, d.shear_record_strain);
  // Only the early stop adds a line, with the rule's numbers: a case run to its final strain keeps
  // the text (and the cache key) it had before the knob existed.
  if (d.fidelity.shear_stop == ShearStop::after_peak) {
    const auto& [drop, strain_window, rows, minimum_strain] = kPeakConfirmation;
    text += fmt::format(
        "shear_stop=after_peak\npeak_drop={:.17g}\npeak_strain_window={:.17g}\npeak_rows={}\n"
        "peak_minimum_strain={:.17g}\n",
        drop, strain_window, rows, minimum_strain);
  }
  return text;
}

std::string preparation_key(const CaseDescription& d) { return node_key("preparation", preparation_key_text(d)); }
std::string case_key(const CaseDescription& d) { return node_key("case", case_key_text(d)); }

std::string CaseDescription::preparation_canonical_text() const { return preparation_key_text(*this); }
std::string CaseDescription::case_canonical_text() const { return case_key_text(*this); }

}  // namespace triax
