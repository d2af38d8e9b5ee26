#pragma once
// Scenes and independent reference evaluations shared by the engine tests. Everything here is
// written from docs/model.md, not taken from the engine, so that the tests compare against it.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

#include "engine/core/vec3.h"
#include "engine/material/material.h"
#include "engine/particles/packing.h"

namespace triax::test {

// ---- effective values and Hertz, from docs/model.md#contact-mechanics and eq. hertz-force
// -----------------------------------

/// 1/E* = (1−ν²)/E + (1−ν²)/E for two spheres of one material, Pa
inline double effective_modulus_of(double young_modulus, double poisson_ratio) {
  const double compliance = (1.0 - poisson_ratio * poisson_ratio) / young_modulus;
  return 1.0 / (compliance + compliance);
}
/// 1/G* = (2−ν)/G + (2−ν)/G, G = E/(2(1+ν)), Pa
inline double effective_shear_modulus_of(double young_modulus, double poisson_ratio) {
  const double shear_modulus = young_modulus / (2.0 * (1.0 + poisson_ratio));
  const double compliance = (2.0 - poisson_ratio) / shear_modulus;
  return 1.0 / (compliance + compliance);
}
/// Fn = (4/3) E* sqrt(R*) α^(3/2), N
inline double hertz_force(double effective_modulus, double effective_radius, double overlap) {
  return overlap > 0.0 ? 4.0 / 3.0 * effective_modulus * std::sqrt(effective_radius) * std::pow(overlap, 1.5) : 0.0;
}
/// kn = dFn/dα = 2 E* sqrt(R* α), N/m
inline double hertz_stiffness(double effective_modulus, double effective_radius, double overlap) {
  return overlap > 0.0 ? 2.0 * effective_modulus * std::sqrt(effective_radius * overlap) : 0.0;
}
/// Elastic energy ∫ Fn dα = (8/15) E* sqrt(R*) α^(5/2), J
inline double hertz_energy(double effective_modulus, double effective_radius, double overlap) {
  return overlap > 0.0 ? 8.0 / 15.0 * effective_modulus * std::sqrt(effective_radius) * std::pow(overlap, 2.5) : 0.0;
}
/// m = ρ (4/3) π R³, kg
inline double sphere_mass_of(double density, double radius) {
  return density * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
}

// ---- periodic geometry --------------------------------------------------------------------------

/// The nearest periodic image of the separation `d` in a cuboid of `edges` (m).
inline Vec3 nearest_image(Vec3 d, const Vec3& edges) {
  for (int k = 0; k < 3; ++k) d[k] -= edges[k] * std::nearbyint(d[k] / edges[k]);
  return d;
}

struct BrutePair {
  std::size_t i, j;  ///< i < j
  Vec3 branch;       ///< from i to the nearest image of j, m
  double overlap;    ///< Ri + Rj − |branch|, m
};

/// Every pair (all N²/2 of them) whose nearest-image gap is below `padding` (m).
/// Positions of `packing` in cell units, each component wrapped into [0, 1).
inline std::vector<Vec3> scaled_positions(const Packing& packing) {
  std::vector<Vec3> out;
  for (const Vec3& x : packing.positions) {
    const Vec3 s{x.x / packing.cell_edges.x, x.y / packing.cell_edges.y, x.z / packing.cell_edges.z};
    out.push_back(s - Vec3{std::floor(s.x), std::floor(s.y), std::floor(s.z)});
  }
  return out;
}

inline std::vector<BrutePair> brute_force_pairs(const std::vector<Vec3>& positions, const std::vector<double>& radii,
                                                const Vec3& edges, double padding) {
  std::vector<BrutePair> out;
  for (std::size_t i = 0; i < positions.size(); ++i)
    for (std::size_t j = i + 1; j < positions.size(); ++j) {
      const Vec3 l = nearest_image(positions[j] - positions[i], edges);
      const double overlap = radii[i] + radii[j] - norm(l);
      if (overlap > -padding) out.push_back({i, j, l, overlap});
    }
  return out;
}

// ---- scenes -------------------------------------------------------------------------------------

/// The reference PSD of docs/model.md#particles-and-material: diameter (m) and count out of 5206.
inline constexpr std::array<std::pair<double, int>, 8> kReferencePsd{{{0.15e-3, 614},
                                                                      {0.18e-3, 911},
                                                                      {0.20e-3, 783},
                                                                      {0.22e-3, 811},
                                                                      {0.25e-3, 1027},
                                                                      {0.275e-3, 583},
                                                                      {0.30e-3, 318},
                                                                      {0.355e-3, 159}}};

/// Radii (m) of about `count` spheres in the proportions of the reference PSD (rounded counts).
inline std::vector<double> psd_radii(int count) {
  std::vector<double> radii;
  for (const auto& [diameter, reference_count] : kReferencePsd) {
    const int n = static_cast<int>(std::lround(static_cast<double>(reference_count) * count / 5206.0));
    radii.insert(radii.end(), static_cast<std::size_t>(n), 0.5 * diameter);
  }
  return radii;
}

/// Spheres of `radii` at uniform random positions in a cubic cell of the given solid fraction.
/// With `allow_overlap` false, positions are drawn again until the sphere overlaps none placed.
inline Packing random_packing(std::vector<double> radii, double solid_fraction, std::uint64_t seed,
                              bool allow_overlap) {
  Packing packing;
  double solid = 0.0;
  for (double r : radii) solid += 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double edge = std::cbrt(solid / solid_fraction);
  packing.cell_edges = {edge, edge, edge};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // Largest first, so that rejection sampling places the hard ones while there is room.
  std::sort(radii.begin(), radii.end(), [](double a, double b) { return a > b; });
  for (double r : radii) {
    Vec3 x;
    for (int attempt = 0;; ++attempt) {
      x = {unit(rng) * edge, unit(rng) * edge, unit(rng) * edge};
      if (allow_overlap) break;
      bool free = true;
      for (std::size_t k = 0; k < packing.size() && free; ++k)
        free = norm(nearest_image(x - packing.positions[k], packing.cell_edges)) > r + packing.radii[k];
      if (free) break;
      if (attempt > 100000) throw std::runtime_error("random_packing: no room; lower the solid fraction");
    }
    packing.positions.push_back(x);
    packing.radii.push_back(r);
  }
  return packing;
}

/// Random velocities (each component uniform in [−speed, speed], m/s), centre-of-mass motion removed.
inline void add_random_velocities(Packing& packing, double density, double speed, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> component(-speed, speed);
  Vec3 momentum;
  double total_mass = 0.0;
  packing.velocities.resize(packing.size());
  for (std::size_t i = 0; i < packing.size(); ++i) {
    packing.velocities[i] = {component(rng), component(rng), component(rng)};
    const double m = sphere_mass_of(density, packing.radii[i]);
    momentum += packing.velocities[i] * m;
    total_mass += m;
  }
  for (Vec3& v : packing.velocities) v -= momentum * (1.0 / total_mass);
}

// ---- the modified JKR bond, from docs/model.md#cement-bond ------------------------------------------------

/// A pair and its modified JKR bond (docs/model.md#cement-bond, eqs. jkr-overlap to jkr-failure-overlap in SI), the
/// effective values from #contact-mechanics; the stable branch's contact radius by bisection on eq. jkr-overlap.
struct JkrReference {
  double effective_modulus;        // E*, Pa
  double effective_shear_modulus;  // G*, Pa
  double effective_radius;         // R*, m
  double bond_strength;            // Γ, J/m²

  static JkrReference of(double radius1, double radius2, double bond_strength, double young = 70e9,
                         double poisson = 0.3) {
    const double shear = young / (2.0 * (1.0 + poisson));
    return {1.0 / (2.0 * (1.0 - poisson * poisson) / young), 1.0 / (2.0 * (2.0 - poisson) / shear),
            1.0 / (1.0 / radius1 + 1.0 / radius2), bond_strength};
  }
  double E() const { return effective_modulus; }
  double R() const { return effective_radius; }
  double gamma() const { return bond_strength; }

  /// eq. jkr-overlap
  double overlap(double a) const { return a * a / R() - std::sqrt(2.0 * std::numbers::pi * gamma() * a / E()); }
  /// eq. jkr-force
  double force(double a) const {
    return 4.0 * E() * a * a * a / (3.0 * R()) - std::sqrt(8.0 * std::numbers::pi * gamma() * E() * a * a * a);
  }
  /// eq. jkr-critical-force
  double critical_force() const { return 1.5 * std::numbers::pi * gamma() * R(); }
  /// eq. jkr-failure-overlap
  double failure_overlap() const {
    const double fnc = critical_force();
    return std::cbrt(3.0 * fnc * fnc / (16.0 * R() * E() * E()));
  }
  double break_overlap() const { return -failure_overlap() / std::pow(3.0, 2.0 / 3.0); }
  /// a at the maximum tension: a³ = 3 R* Fnc / (4 E*)
  double critical_contact_radius() const { return std::cbrt(3.0 * R() * critical_force() / (4.0 * E())); }
  /// a ≥ a_c with overlap(a) = α, by bisection on eq. jkr-overlap.
  double contact_radius(double alpha) const {
    double lo = critical_contact_radius(), hi = 2.0 * lo + 2.0 * std::sqrt(R() * std::abs(alpha));
    while (overlap(hi) < alpha) hi *= 2.0;
    for (int k = 0; k < 4000; ++k) {
      const double mid = 0.5 * (lo + hi);
      if (mid <= lo || mid >= hi) break;
      (overlap(mid) < alpha ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
  /// Fn on the stable branch at α, from the bisection root.
  double force_at_overlap(double alpha) const { return force(contact_radius(alpha)); }
  double hertz_force(double alpha) const {
    return alpha > 0 ? 4.0 / 3.0 * E() * std::sqrt(R()) * std::pow(alpha, 1.5) : 0.0;
  }
};

}  // namespace triax::test
