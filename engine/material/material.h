#pragma once
// Elastic solid of the spheres and the effective pair values of docs/model.md#contact-mechanics.
#include <cmath>
#include <numbers>

namespace triax {

struct Material {
  double young_modulus = 70e9;  ///< E, Pa
  double poisson_ratio = 0.3;   ///< ν, dimensionless
  double density = 2.605e15;    ///< ρ, kg/m³ (2605 kg/m³ scaled by 1e12, docs/model.md#particles-and-material)

  /// G = E / (2(1+ν)), Pa
  [[nodiscard]] double shear_modulus() const { return young_modulus / (2.0 * (1.0 + poisson_ratio)); }
  /// E* of two spheres of this material: 1/E* = 2(1−ν²)/E, Pa
  [[nodiscard]] double effective_modulus() const {
    return young_modulus / (2.0 * (1.0 - poisson_ratio * poisson_ratio));
  }
  /// G* of two spheres of this material: 1/G* = 2(2−ν)/G, Pa
  [[nodiscard]] double effective_shear_modulus() const { return shear_modulus() / (2.0 * (2.0 - poisson_ratio)); }
  /// Mass of a sphere of radius `radius` (m), kg
  [[nodiscard]] double sphere_mass(double radius) const {
    return density * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  }
  /// Rayleigh time of a sphere of radius `radius` (m), docs/model.md#time-step, s
  [[nodiscard]] double rayleigh_time(double radius) const {
    return std::numbers::pi * radius * std::sqrt(density / shear_modulus()) / (0.1631 * poisson_ratio + 0.8766);
  }
};

/// 1/R* = 1/R1 + 1/R2, m
inline double effective_radius(double radius1, double radius2) { return radius1 * radius2 / (radius1 + radius2); }
/// m* = m1 m2 / (m1 + m2), kg
inline double effective_mass(double mass1, double mass2) { return mass1 * mass2 / (mass1 + mass2); }

}  // namespace triax
