#pragma once
// Observables of a scene (docs/model.md#periodic-cell-and-stress): Love–Weber stress from the elastic contact forces
// (damping excluded), p, q, void ratio, coordination, kinetic energy, unbalanced force ratio,
// inertial number.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include <Eigen/Core>

#include "engine/dynamics/simulation.h"
#include "engine/material/material.h"
#include "engine/particles/contact_network.h"

namespace triax {

struct Observables {
  Eigen::Matrix3d stress = Eigen::Matrix3d::Zero();  ///< σ, Pa, compression positive
  double mean_stress = 0.0;                          ///< p = tr σ / 3, Pa
  double deviator_stress = 0.0;                      ///< q = σzz − (σxx + σyy)/2, Pa (axial z)
  double void_ratio = 0.0;                           ///< e = V/Vs − 1
  double volume = 0.0;                               ///< cell volume V, m³
  /// Contacts C: the pairs that carry a force — touching (α > 0), or bonded and held in tension
  /// (α_break < α ≤ 0, still a JKR contact area), docs/model.md#periodic-cell-and-stress.
  std::int64_t contacts = 0;
  std::int64_t bonded_contacts = 0;             ///< contacts holding an intact bond (every intact bond)
  std::int64_t unbonded_contacts = 0;           ///< touching pairs without a bond (Hertz or broken)
  std::int64_t tensile_bonded_contacts = 0;     ///< bonded contacts with α ≤ 0 (in tension)
  std::int64_t bonds_intact = 0;                ///< intact bonds, touching or in tension
  std::int64_t particles_without_contact = 0;   ///< N0
  std::int64_t particles_with_one_contact = 0;  ///< N1
  double coordination = 0.0;                    ///< Z = 2C/N
  double mechanical_coordination = 0.0;         ///< Zm = (2C − N1)/(N − N0 − N1)
  double kinetic_energy = 0.0;                  ///< Σ ½ m |v_fluct|², J
  double unbalanced_force_ratio = 0.0;          ///< mean |Σ elastic forces on a particle| / mean |contact force|
  double mean_contact_force = 0.0;              ///< N
  double inertial_number = 0.0;                 ///< I = ε̇max d_mean sqrt(ρ/p)
};

/// Computes every observable of the current state. Serial and in a fixed order: deterministic.
template <class Law, Rotation R>
Observables observe(const Simulation<Law, R>& sim, const Material& material) {
  Observables out;
  const std::size_t n = sim.size();
  std::vector<int> contacts_of(n, 0);
  std::vector<Vec3> net_force(n, Vec3{});
  double force_sum = 0.0;
  std::int64_t force_count = 0;
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  const Law& law = sim.law();
  sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3& l, double overlap,
                        const typename Law::History& history) {
    bool bonded = false;
    if constexpr (Law::kHasBonds) bonded = Law::is_bonded(history);
    out.bonds_intact += bonded ? 1 : 0;
    if (!Law::interacts(overlap, history)) return;
    const double distance = norm(l);
    const Vec3 normal = l * (1.0 / distance);
    const double ri = sim.radius(i), rj = sim.radius(j);
    const ElasticForce elastic = law.elastic_force(overlap, ri * rj / (ri + rj), history);
    const Vec3 on_i = elastic.tangential - normal * elastic.normal;
    // σ = −(1/V) Σ f_on_i ⊗ l: a repulsive contact gives compression (positive).
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) sum(a, b) -= on_i[a] * l[b];
    net_force[i] += on_i;
    net_force[j] -= on_i;
    force_sum += norm(on_i);
    ++force_count;
    ++out.contacts;
    ++(bonded ? out.bonded_contacts : out.unbonded_contacts);
    out.tensile_bonded_contacts += bonded && !(overlap > 0.0) ? 1 : 0;
    ++contacts_of[i];
    ++contacts_of[j];
  });
  out.volume = sim.cell().volume();
  out.stress = sum / out.volume;
  out.mean_stress = out.stress.trace() / 3.0;
  out.deviator_stress = out.stress(2, 2) - 0.5 * (out.stress(0, 0) + out.stress(1, 1));

  double solid = 0.0, diameter_sum = 0.0, unbalanced_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = sim.radius(i);
    solid += 4.0 / 3.0 * std::numbers::pi * r * r * r;
    diameter_sum += 2.0 * r;
    out.kinetic_energy += 0.5 * sim.mass(i) * norm2(sim.velocity(i));
    unbalanced_sum += norm(net_force[i]);
    if (contacts_of[i] == 0) ++out.particles_without_contact;
    if (contacts_of[i] == 1) ++out.particles_with_one_contact;
  }
  out.void_ratio = out.volume / solid - 1.0;
  out.coordination = n ? 2.0 * static_cast<double>(out.contacts) / static_cast<double>(n) : 0.0;
  const double active = static_cast<double>(n) - static_cast<double>(out.particles_without_contact) -
                        static_cast<double>(out.particles_with_one_contact);
  out.mechanical_coordination =
      active > 0
          ? (2.0 * static_cast<double>(out.contacts) - static_cast<double>(out.particles_with_one_contact)) / active
          : 0.0;
  out.mean_contact_force = force_count ? force_sum / static_cast<double>(force_count) : 0.0;
  out.unbalanced_force_ratio =
      out.mean_contact_force > 0.0 ? (unbalanced_sum / static_cast<double>(n)) / out.mean_contact_force : 0.0;
  const Vec3& rates = sim.cell().true_strain_rates();
  const double rate = std::max({std::abs(rates.x), std::abs(rates.y), std::abs(rates.z)});
  const double mean_diameter = n ? diameter_sum / static_cast<double>(n) : 0.0;
  out.inertial_number =
      out.mean_stress > 0.0 ? rate * mean_diameter * std::sqrt(material.density / out.mean_stress) : 0.0;
  return out;
}

/// The bonds and contacts of the current state, in the order observe() visits them, with the
/// same definitions: its bonds_intact and contacts are the sizes of the lists.
template <class Law, Rotation R>
ContactNetwork observe_network(const Simulation<Law, R>& sim) {
  ContactNetwork out;
  const Law& law = sim.law();
  // The whole cells a scaled coordinate lies beyond [0, 1): what wrapping it removes.
  const auto cells_of = [](double s) {
    double n = std::floor(s);
    if (s - n >= 1.0) n += 1.0;  // as the simulation's wrap, which maps such an s to 0
    return static_cast<std::int32_t>(n);
  };
  sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t p, const Vec3& l, double overlap,
                        const typename Law::History& history) {
    const ImageShift& shift = sim.neighbours().shift(p);
    const Vec3 si = sim.scaled(i), sj = sim.scaled(j);
    const ParticlePair pair{sim.original_index(i),
                            sim.original_index(j),
                            {cells_of(sj.x) - cells_of(si.x) + shift.x, cells_of(sj.y) - cells_of(si.y) + shift.y,
                             cells_of(sj.z) - cells_of(si.z) + shift.z}};
    bool bonded = false;
    if constexpr (Law::kHasBonds) bonded = Law::is_bonded(history);
    if (bonded) out.bonds.push_back(pair);
    if (!Law::interacts(overlap, history)) return;
    const Vec3 normal = l * (1.0 / norm(l));
    const double ri = sim.radius(i), rj = sim.radius(j);
    const ElasticForce elastic = law.elastic_force(overlap, ri * rj / (ri + rj), history);
    out.contacts.push_back(pair);
    out.normal_forces.push_back(normal * (-elastic.normal));
    out.tangential_forces.push_back(elastic.tangential);
  });
  return out;
}

}  // namespace triax
