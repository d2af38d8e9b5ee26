#pragma once
// The modified JKR cement bond (docs/model.md#cement-bond): the JKR relations of one pair
// (`JkrBond`) and the JKR normal slot of the bonded law (`JkrNormal`, over SIMD lanes). The law
// that uses them is engine/contact/bonded_hertz_mindlin.h.
//
// Scaled form used throughout (exact rewriting of eqs. jkr-overlap to jkr-critical-force): with a_c the contact radius
// at the maximum tension (a_c³ = 3 R* Fnc / (4 E*)), α_c = a_c²/R* and t = sqrt(a / a_c),
//     α = α_c (t⁴ − 4t/3)        Fn = Fnc (t⁶ − 2t³)
// The stable branch is t ≥ 1; t = 1 is the maximum tension Fn = −Fnc at α = −α_c/3 = −αf/3^(2/3).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "engine/contact/contact_kinematics.h"
#include "engine/core/lanes.h"
#include "engine/material/material.h"

namespace triax {

/// Root t ≥ 1 of t⁴ − 4t/3 = `scaled_overlap` (= α/α_c), the stable JKR branch; t = sqrt(a/a_c).
/// Safeguarded Newton: g(t) = t⁴ − 4t/3 − α/α_c is convex and increasing on t ≥ 1 (g' ≥ 8/3); from
/// the lower bound t0 = (α/α_c + 4/3)^(1/4) (g(t0) = (4/3)(1 − t0) ≤ 0) the first step lands above
/// the root and the iterates then decrease to it. Worst relative error in t over the whole branch
/// after 1, 2, 3, 4 steps: 2.7e-3, 1.3e-5, 2.7e-10, 1.3e-19 (40-digit arithmetic), so four steps
/// reach rounding; a fixed count keeps the force loop free of data-dependent branches. Below the
/// branch end (α/α_c ≤ −1/3) the argument is clamped to it and the root is 1. `Real` is double or
/// LaneReal (the same operations on every lane).
template <class Real>
inline Real jkr_stable_root(const Real& scaled_overlap) {
  const Real four_thirds(4.0 / 3.0);
  const Real clamped = maximum(scaled_overlap, Real(-1.0 / 3.0));
  Real t = square_root(square_root(clamped + four_thirds));
  for (int step = 0; step < 4; ++step) {
    const Real t3 = t * t * t;
    t = t - (t3 * t - four_thirds * t - clamped) / (Real(4.0) * t3 - four_thirds);
  }
  return maximum(Real(1.0), t);
}

/// The JKR relations of one pair, fixed by E*, R* and the bond strength Γ (docs/model.md#cement-bond).
class JkrBond {
 public:
  /// `effective_modulus` E* (Pa), `effective_radius` R* (m), `bond_strength` Γ (J/m², > 0).
  JkrBond(double effective_modulus, double effective_radius, double bond_strength)
      : critical_force_(1.5 * std::numbers::pi * bond_strength * effective_radius),
        critical_contact_radius_(std::cbrt(0.75 * effective_radius * critical_force_ / effective_modulus)),
        overlap_scale_(critical_contact_radius_ * critical_contact_radius_ / effective_radius) {}

  /// The relations of a pair bonded with `break_overlap` α_break = −α_c/3 (m, as bond() stored
  /// it): a_c = sqrt(α_c R*) instead of a cube root, for the force loop.
  static JkrBond of_bond(double effective_modulus, double effective_radius, double bond_strength,
                         double break_overlap) {
    JkrBond relations;
    relations.critical_force_ = 1.5 * std::numbers::pi * bond_strength * effective_radius;
    relations.overlap_scale_ = -3.0 * break_overlap;
    relations.critical_contact_radius_ = std::sqrt(relations.overlap_scale_ * effective_radius);
    (void)effective_modulus;
    return relations;
  }

  /// Fnc = 1.5 π Γ R*, magnitude of the largest tensile force, N (docs/model.md eq. jkr-critical-force)
  [[nodiscard]] double critical_force() const { return critical_force_; }
  /// a_c, contact radius at the maximum tension: a_c³ = 3 R* Fnc / (4 E*), m
  [[nodiscard]] double critical_contact_radius() const { return critical_contact_radius_; }
  /// αf = (3 Fnc² / (16 R* E*²))^(1/3) = α_c / 3^(1/3), m (> 0) (docs/model.md eq. jkr-failure-overlap)
  [[nodiscard]] double failure_overlap() const { return overlap_scale_ / std::cbrt(3.0); }
  /// α_break = −αf / 3^(2/3) = −α_c / 3, m (< 0): the maximum tension, where the modified bond breaks.
  [[nodiscard]] double break_overlap() const { return -overlap_scale_ / 3.0; }

  /// α(a) = a²/R* − sqrt(2π Γ a / E*), m (docs/model.md eq. jkr-overlap); `contact_radius` a in m.
  [[nodiscard]] double overlap_at(double contact_radius) const {
    const double t = std::sqrt(contact_radius / critical_contact_radius_);
    return overlap_scale_ * (t * t * t * t - 4.0 / 3.0 * t);
  }
  /// Fn(a) = 4 E* a³/(3 R*) − sqrt(8π Γ E* a³), N, negative tensile (docs/model.md eq. jkr-force)
  [[nodiscard]] double normal_force_at(double contact_radius) const {
    const double t3 = std::pow(contact_radius / critical_contact_radius_, 1.5);
    return critical_force_ * t3 * (t3 - 2.0);
  }

  /// The stable-branch state at overlap α (m, ≥ α_break; clamped to the branch end below).
  struct State {
    double contact_radius;  ///< a, m
    double normal_force;    ///< Fn, N, negative tensile
  };
  [[nodiscard]] State at_overlap(double overlap) const {
    const double t = jkr_stable_root<double>(overlap / overlap_scale_);
    const double t3 = t * t * t;
    return {critical_contact_radius_ * t * t, critical_force_ * t3 * (t3 - 2.0)};
  }
  /// a on the stable branch of eq. jkr-overlap at overlap α (m), m
  [[nodiscard]] double contact_radius(double overlap) const { return at_overlap(overlap).contact_radius; }
  /// Fn (eq. jkr-force) on the stable branch at overlap α (m), N, negative tensile
  [[nodiscard]] double normal_force(double overlap) const { return at_overlap(overlap).normal_force; }

 private:
  JkrBond() = default;

  double critical_force_;           ///< Fnc, N
  double critical_contact_radius_;  ///< a_c, m
  double overlap_scale_;            ///< α_c = a_c²/R*, m
};

/// The JKR normal slot of a bonded pair (docs/model.md#cement-bond), over one contact or a SIMD
/// batch, from the α_break its bond stored (the scaled form at the top of this file).
class JkrNormal {
 public:
  /// `bond_strength` Γ, J/m²
  explicit JkrNormal(double bond_strength) : bond_strength_(bond_strength) {}

  template <class Real>
  struct Contact {
    Real contact_radius;  ///< a on the stable branch, m
    Real normal_force;    ///< Fn (eq. jkr-force), N, negative tensile
    Real critical_force;  ///< Fnc = 1.5 π Γ R* (eq. jkr-critical-force), N
  };

  /// The state at the contact's overlap, for a bond of scale `overlap_scale` α_c = −3 α_break (m).
  template <class Real>
  [[nodiscard]] Contact<Real> at(const ContactGeometry<Real>& contact, const Real& overlap_scale) const {
    // α_c = −3 α_break, a_c = sqrt(α_c R*), t = sqrt(a/a_c).
    const Real t = jkr_stable_root<Real>(contact.overlap / overlap_scale);
    const Real t3 = t * t * t;
    const Real critical_force = Real(1.5 * std::numbers::pi * bond_strength_) * contact.effective_radius;
    return {square_root(overlap_scale * contact.effective_radius) * t * t, critical_force * t3 * (t3 - Real(2.0)),
            critical_force};
  }

 private:
  double bond_strength_;  ///< Γ, J/m²
};

}  // namespace triax
