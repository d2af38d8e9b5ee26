#pragma once
// The modified JKR cement bond (docs/model.md#cement-bond): the JKR relations of one pair
// (`JkrBond`) and the JKR normal slot of the bonded law (`JkrNormal`, over SIMD lanes). The law
// that uses them is engine/contact/bonded_hertz_mindlin.h.
//
// Scaled form of the relations (exact rewriting of eqs. jkr-overlap to jkr-critical-force): with a_c the contact radius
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

/// b = sqrt(a) (m^½) on the stable JKR branch. Eq. jkr-overlap times R*, in b:
///     f(b) = b⁴ − p b − R* α = 0,   p = R* sqrt(2π Γ / E*)  (`adhesion`, m^(3/2))
/// (with b_c = sqrt(a_c), b_c⁴ = α_c R* and p b_c = (4/3) α_c R*, this is the scaled form above
/// in t = b/b_c: no division by α_c, and a = b² without a square root). `overlap_radius` R* α and
/// `break_overlap_radius` R* α_break (m², < 0 for a bond; the branch end, b = b_c) must satisfy
/// R* α ≥ R* α_break (the caller clamps). f is convex and increasing on b ≥ b_c. From the lower
/// bound b0 = (R* α − 4 R* α_break)^(1/4) (t0 = (α/α_c + 4/3)^(1/4); approximate_fourth_root),
/// two Householder steps of order 3 (convergence of order four; one division each, the first
/// by approximate_reciprocal):
///     b ← b − f (2f'² − f f″) / (2f'³ − 2 f f' f″ + f² f‴/3)
/// Worst relative error in b over the whole branch after 1, 2 steps: 3.5e-6, 2.8e-22 (60-digit
/// arithmetic), so two steps reach rounding; a fixed count keeps the force loop free of
/// data-dependent branches. A lane without a bond (α_break = 0, R* α ≥ 0) stays finite.
/// `Real` is double or LaneReal (the same operations on every lane).
template <class Real>
inline Real jkr_stable_root(const Real& overlap_radius, const Real& adhesion, const Real& break_overlap_radius) {
  // Every product feeds a sum through multiply_add (or none): one contact and a lane round alike.
  Real b = approximate_fourth_root(multiply_add(Real(-4.0), break_overlap_radius, overlap_radius));
  for (int step = 0; step < 2; ++step) {
    const Real b2 = b * b;
    const Real f = multiply_add(b2, b2, -multiply_add(adhesion, b, overlap_radius));
    const Real slope = multiply_add(Real(4.0) * b2, b, -adhesion);  // f'
    const Real curvature = Real(12.0) * b2;                         // f″ (f‴/3 = 8 b)
    const Real twice_slope2 = Real(2.0) * slope * slope;
    const Real numerator = f * multiply_add(-f, curvature, twice_slope2);
    const Real denominator =
        multiply_add(slope, multiply_add(Real(-2.0) * f, curvature, twice_slope2), Real(8.0) * f * f * b);
    // The first step's result is good to 3.5e-6 only: a reciprocal to 1e-8 changes it by < 1e-9 of that.
    b = b - (step == 0 ? numerator * approximate_reciprocal(denominator) : numerator / denominator);
  }
  return b;
}

/// The JKR normal slot of a bonded pair (docs/model.md#cement-bond), over one contact or a SIMD
/// batch, from the α_break its bond stored: a = b² from jkr_stable_root and, with b⁴/R* = α + p b/R*
/// in eq. jkr-force, Fn = 4 E* a³/(3 R*) − sqrt(8π Γ E* a³) = a ((4/3) E* α − (1/3) sqrt(8π Γ E*) b).
class JkrNormal {
 public:
  /// `effective_modulus` E* (Pa), `bond_strength` Γ (J/m²)
  JkrNormal(double effective_modulus, double bond_strength)
      : adhesion_per_radius_(std::sqrt(2.0 * std::numbers::pi * bond_strength / effective_modulus)),
        force_modulus_(4.0 / 3.0 * effective_modulus),
        force_adhesion_(std::sqrt(8.0 * std::numbers::pi * bond_strength * effective_modulus) / 3.0),
        critical_force_per_radius_(1.5 * std::numbers::pi * bond_strength) {}

  template <class Real>
  struct Contact {
    Real contact_radius;  ///< a on the stable branch, m
    Real normal_force;    ///< Fn (eq. jkr-force), N, negative tensile
    Real critical_force;  ///< Fnc = 1.5 π Γ R* (eq. jkr-critical-force), N
  };

  /// The state at `overlap` α (m; clamped to the branch end below `break_overlap`) of a pair of
  /// `effective_radius` R* (m) whose bond stored `break_overlap` α_break (m, < 0). A lane
  /// without a bond (α_break = 0) gives finite numbers for the caller to mask.
  template <class Real>
  [[nodiscard]] Contact<Real> at(const Real& overlap, const Real& effective_radius, const Real& break_overlap) const {
    const Real clamped = maximum(overlap, break_overlap);
    const Real root = jkr_stable_root<Real>(effective_radius * clamped, Real(adhesion_per_radius_) * effective_radius,
                                            effective_radius * break_overlap);
    const Real contact_radius = root * root;
    const Real adhesive_part = Real(force_adhesion_) * root;
    return {contact_radius, contact_radius * multiply_add(Real(force_modulus_), clamped, -adhesive_part),
            Real(critical_force_per_radius_) * effective_radius};
  }
  template <class Real>
  [[nodiscard]] Contact<Real> at(const ContactGeometry<Real>& contact, const Real& break_overlap) const {
    return at<Real>(contact.overlap, contact.effective_radius, break_overlap);
  }

 private:
  double adhesion_per_radius_;        ///< sqrt(2π Γ / E*), m^(-½): p = R* times this
  double force_modulus_;              ///< (4/3) E*, Pa
  double force_adhesion_;             ///< sqrt(8π Γ E*) / 3, N/m^(3/2)
  double critical_force_per_radius_;  ///< 1.5 π Γ, N/m
};

/// The JKR relations of one pair, fixed by E*, R* and the bond strength Γ (docs/model.md#cement-bond).
class JkrBond {
 public:
  /// `effective_modulus` E* (Pa), `effective_radius` R* (m), `bond_strength` Γ (J/m², > 0).
  JkrBond(double effective_modulus, double effective_radius, double bond_strength)
      : slot_(effective_modulus, bond_strength),
        effective_radius_(effective_radius),
        critical_force_(1.5 * std::numbers::pi * bond_strength * effective_radius),
        critical_contact_radius_(std::cbrt(0.75 * effective_radius * critical_force_ / effective_modulus)),
        overlap_scale_(critical_contact_radius_ * critical_contact_radius_ / effective_radius),
        break_overlap_(-overlap_scale_ / 3.0) {}

  /// The relations of a pair bonded with `break_overlap` α_break = −α_c/3 (m, as bond() stored
  /// it; the force loop's α_break): a_c = sqrt(α_c R*) instead of a cube root.
  static JkrBond of_bond(double effective_modulus, double effective_radius, double bond_strength,
                         double break_overlap) {
    const double overlap_scale = -3.0 * break_overlap;
    return JkrBond(JkrNormal(effective_modulus, bond_strength), effective_radius,
                   1.5 * std::numbers::pi * bond_strength * effective_radius,
                   std::sqrt(overlap_scale * effective_radius), overlap_scale, break_overlap);
  }

  /// Fnc = 1.5 π Γ R*, magnitude of the largest tensile force, N (docs/model.md eq. jkr-critical-force)
  [[nodiscard]] double critical_force() const { return critical_force_; }
  /// a_c, contact radius at the maximum tension: a_c³ = 3 R* Fnc / (4 E*), m
  [[nodiscard]] double critical_contact_radius() const { return critical_contact_radius_; }
  /// αf = (3 Fnc² / (16 R* E*²))^(1/3) = α_c / 3^(1/3), m (> 0) (docs/model.md eq. jkr-failure-overlap)
  [[nodiscard]] double failure_overlap() const { return overlap_scale_ / std::cbrt(3.0); }
  /// α_break = −αf / 3^(2/3) = −α_c / 3, m (< 0): the maximum tension, where the modified bond breaks.
  [[nodiscard]] double break_overlap() const { return break_overlap_; }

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

  /// The stable-branch state at overlap α (m, ≥ α_break; clamped to the branch end below): the
  /// force loop's JKR slot (JkrNormal) for this pair.
  struct State {
    double contact_radius;  ///< a, m
    double normal_force;    ///< Fn, N, negative tensile
  };
  [[nodiscard]] State at_overlap(double overlap) const {
    const JkrNormal::Contact<double> state = slot_.at<double>(overlap, effective_radius_, break_overlap_);
    return {state.contact_radius, state.normal_force};
  }
  /// a on the stable branch of eq. jkr-overlap at overlap α (m), m
  [[nodiscard]] double contact_radius(double overlap) const { return at_overlap(overlap).contact_radius; }
  /// Fn (eq. jkr-force) on the stable branch at overlap α (m), N, negative tensile
  [[nodiscard]] double normal_force(double overlap) const { return at_overlap(overlap).normal_force; }

 private:
  JkrBond(const JkrNormal& slot, double effective_radius, double critical_force, double critical_contact_radius,
          double overlap_scale, double break_overlap)
      : slot_(slot),
        effective_radius_(effective_radius),
        critical_force_(critical_force),
        critical_contact_radius_(critical_contact_radius),
        overlap_scale_(overlap_scale),
        break_overlap_(break_overlap) {}

  JkrNormal slot_;                  ///< the force loop's slot of these E* and Γ
  double effective_radius_;         ///< R*, m
  double critical_force_;           ///< Fnc, N
  double critical_contact_radius_;  ///< a_c, m
  double overlap_scale_;            ///< α_c = a_c²/R*, m
  double break_overlap_;            ///< α_break = −α_c/3, m
};

}  // namespace triax
