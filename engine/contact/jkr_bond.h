#pragma once
// The modified JKR cement bond (docs/model.md#cement-bond): the JKR relations of one pair, and the bonded
// contact law `BondedHertzMindlin` (state machine Hertz → bonded → broken) with the interface of
// HertzMindlin, templated into the force loop.
//
// Scaled form used throughout (exact rewriting of eqs. jkr-overlap to jkr-critical-force): with a_c the contact radius at the
// maximum tension (a_c³ = 3 R* Fnc / (4 E*)), α_c = a_c²/R* and t = sqrt(a / a_c),
//     α = α_c (t⁴ − 4t/3)        Fn = Fnc (t⁶ − 2t³)
// The stable branch is t ≥ 1; t = 1 is the maximum tension Fn = −Fnc at α = −α_c/3 = −αf/3^(2/3).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "engine/contact/contact_kinematics.h"
#include "engine/contact/hertz_mindlin.h"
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
  static JkrBond of_bond(double effective_modulus, double effective_radius, double bond_strength, double break_overlap) {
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

/// Lifecycle of a pair under the bonded law (docs/model.md#cement-bond). Zero (hertz) for a new pair.
enum class BondState : std::uint8_t { hertz, bonded, broken };

/// Hertz–Mindlin for unbonded pairs, the modified JKR bond (normal) with Mindlin–Thornton
/// (tangential) and the adhesive Coulomb cap μ (Fn + 2 Fnc) for bonded ones (docs/model.md#tangential-force to #cement-bond).
/// A pair in state hertz or broken computes exactly HertzMindlin (the same code, the same bits).
struct BondedHertzMindlin {
  struct Params {
    double effective_modulus;        ///< E*, Pa
    double effective_shear_modulus;  ///< G*, Pa
    double friction;                 ///< Coulomb coefficient μ, dimensionless
    double damping;                  ///< β of docs/model.md#damping, dimensionless
    double bond_strength;            ///< work of adhesion Γ, J/m² (> 0 for bonds to form)

    static Params from(const Material& material, double friction, double damping, double bond_strength) {
      return {material.effective_modulus(), material.effective_shear_modulus(), friction, damping, bond_strength};
    }
  };

  /// Per-contact history. Value-initialised (History{}) for a new pair: state hertz.
  /// `break_overlap` < 0 exactly while the bond is intact (and until the loop has collected its
  /// break), so the force loop's lanes read the pair's state from one double.
  struct History {
    Vec3 tangential_force;        ///< Ft on i, N; after a break, the last bonded Ft until clear_break
    double tangential_stiffness;  ///< kt at the last update, N/m
    double break_overlap;         ///< α_break of the bond, m (< 0), set by bond(); 0 when no bond holds
    BondState state;
    bool just_broke;              ///< set by the call that broke the bond; the loop collects, then clear_break
  };

  /// How far apart (m) the pair still interacts: |α_break| while bonded, else touching only.
  static constexpr double reach(const History& history) {
    return history.state == BondState::bonded ? -history.break_overlap : 0.0;
  }
  /// True when the pair interacts at `overlap` (m): bonded while α > α_break, else while α > 0.
  static constexpr bool interacts(double overlap, const History& history) {
    return history.state == BondState::bonded ? overlap > history.break_overlap : overlap > 0.0;
  }
  /// The pair stopped interacting. A bonded pair has just been pulled past α_break: the bond
  /// breaks (state broken for good, `just_broke` set, Ft kept for the loop to collect). A Hertz or
  /// broken pair forgets its tangential history, as in HertzMindlin.
  static void separate(History& history) {
    if (history.state == BondState::bonded) {
      history.state = BondState::broken;
      history.just_broke = true;
      return;
    }
    if (history.tangential_stiffness != 0.0) {
      history.tangential_force = Vec3{};
      history.tangential_stiffness = 0.0;
    }
  }
  /// True while the pair holds an intact bond.
  static constexpr bool is_bonded(const History& history) { return history.state == BondState::bonded; }
  /// The loop has recorded the break: the separated pair forgets its tangential history and
  /// its bond.
  static void clear_break(History& history) {
    history.just_broke = false;
    history.tangential_force = Vec3{};
    history.tangential_stiffness = 0.0;
    history.break_overlap = 0.0;
  }

  Params params;
  /// The unbonded law of these parameters (set with them: the law is a value, never mutated).
  HertzMindlin unbonded{{params.effective_modulus, params.effective_shear_modulus, params.friction, params.damping}};
  /// sqrt(kt/kn) = sqrt(4 G*/E*)
  double tangential_damping_ratio = unbonded.tangential_damping_ratio;

  /// The unbonded law these parameters give.
  [[nodiscard]] const HertzMindlin& hertz() const { return unbonded; }
  /// The JKR relations of a pair of effective radius R* (m).
  [[nodiscard]] JkrBond jkr(double effective_radius) const {
    return JkrBond(params.effective_modulus, effective_radius, params.bond_strength);
  }
  /// The JKR relations of a bonded pair, from what bond() stored in its history.
  [[nodiscard]] JkrBond jkr(double effective_radius, const History& history) const {
    return JkrBond::of_bond(params.effective_modulus, effective_radius, params.bond_strength, history.break_overlap);
  }

  /// A Hertz scene's pair history as this law's (state hertz, tangential history kept), bonded
  /// when it touches and `law` has Γ > 0: the bonding event applied to one pair. Returns whether
  /// a bond formed through `bonded`.
  static History from_hertz(const HertzMindlin::History& hertz, const BondedHertzMindlin& law, double overlap,
                            double effective_radius, bool& bonded) {
    History out{hertz.tangential_force, hertz.tangential_stiffness, 0.0, BondState::hertz, false};
    bonded = law.bond(out, overlap, effective_radius);
    return out;
  }

  /// The bonding event (docs/model.md#protocol, bonding): a touching Hertz pair (α > 0, m) becomes bonded; the new
  /// bond takes the JKR force at the current overlap (no offset), tangential history kept.
  /// Broken pairs never re-bond; Γ = 0 forms no bond. Returns true when a bond was formed.
  bool bond(History& history, double overlap, double effective_radius) const {
    if (history.state != BondState::hertz || !(overlap > 0.0) || !(params.bond_strength > 0.0)) return false;
    history.state = BondState::bonded;
    history.break_overlap = jkr(effective_radius).break_overlap();
    return true;
  }

  /// Elastic normal force Fn (N, positive repulsive) at `overlap` (m) for the pair's state.
  [[nodiscard]] double normal_force(double overlap, double effective_radius, const History& history) const {
    if (history.state == BondState::bonded) {
      return interacts(overlap, history) ? jkr(effective_radius, history).normal_force(overlap) : 0.0;
    }
    return hertz().normal_force(overlap, effective_radius);
  }

  /// The kernel over one contact (Real = double) or a SIMD batch (Real = LaneReal), for a pair
  /// that interacts (α > `break_overlap`). `break_overlap` is the history's α_break (m, < 0) for a
  /// bonded pair, 0 otherwise: unbonded lanes execute HertzMindlin's operations exactly, bonded
  /// ones take the JKR contact radius and force (docs/model.md#cement-bond) into the same Mindlin–Thornton
  /// tangential rule with the adhesive cap μ (Fn + 2 Fnc). Updates Ft and kt; returns the total
  /// force on i, the elastic Fn, and for the servo the Hertz kn = 2 E* sqrt(R* α) where α > 0.
  template <class Real>
  ContactForce<Real> force_kernel(const Real& overlap, const Vec3Of<Real>& normal, const Vec3Of<Real>& relative_velocity,
                                  const Real& effective_radius, const Real& effective_mass, const Real& break_overlap,
                                  Vec3Of<Real>& tangential_force, Real& tangential_stiffness, double time_step) const {
    const Real zero(0.0);
    const auto bonded = break_overlap < zero;
    const Real hertz_radius = square_root(effective_radius * overlap);  // docs/model.md eq. hertz-force (NaN when apart)
    const Real hertz_stiffness = Real(2.0 * params.effective_modulus) * hertz_radius;
    Real contact_radius = hertz_radius;
    Real normal_force = hertz_stiffness * overlap * Real(2.0 / 3.0);
    Real sliding_limit = Real(params.friction) * normal_force;
    if (any_lane(bonded)) {
      // Scaled JKR form (top of this file): α_c = −3 α_break, a_c = sqrt(α_c R*), t = sqrt(a/a_c).
      const Real overlap_scale = select(bonded, Real(-3.0) * break_overlap, Real(1.0));
      const Real t = jkr_stable_root<Real>(overlap / overlap_scale);
      const Real t3 = t * t * t;
      const Real critical_force = Real(1.5 * std::numbers::pi * params.bond_strength) * effective_radius;  // eq. jkr-critical-force
      const Real jkr_force = critical_force * t3 * (t3 - Real(2.0));                                      // eq. jkr-force
      contact_radius = select(bonded, square_root(overlap_scale * effective_radius) * t * t, contact_radius);
      normal_force = select(bonded, jkr_force, normal_force);
      sliding_limit = select(bonded, Real(params.friction) * (jkr_force + Real(2.0) * critical_force), sliding_limit);
    }
    // docs/model.md#tangential-force and #damping with the law's contact radius: kn = 2 E* a (damping), kt = 8 G* a.
    const Real normal_stiffness = Real(2.0 * params.effective_modulus) * contact_radius;
    const Real stiffness = Real(8.0 * params.effective_shear_modulus) * contact_radius;
    const Vec3Of<Real> tangential_velocity = update_tangential_force<Real>(
        tangential_force, tangential_stiffness, stiffness, sliding_limit, normal, relative_velocity, time_step);
    const Real normal_speed = dot(relative_velocity, normal);
    const Real normal_damping = Real(2.0 * params.damping) * square_root(effective_mass * normal_stiffness);
    const Real tangential_damping = normal_damping * Real(tangential_damping_ratio);
    return {normal * (normal_damping * normal_speed - normal_force) + tangential_force +
                tangential_velocity * tangential_damping,
            normal_force, select(overlap > zero, hertz_stiffness, zero)};
  }

  /// Total (elastic + damping) force on i; updates the history. `time_step` in s.
  [[nodiscard]] Vec3 force_on_first(const ContactKinematics& contact, History& history, double time_step) const {
    if (!interacts(contact.overlap, history)) {
      separate(history);  // a bond breaks; a Hertz or broken pair is apart: no force
      return Vec3{};
    }
    Vec3Of<double> force{history.tangential_force.x, history.tangential_force.y, history.tangential_force.z};
    const Vec3Of<double> total =
        force_kernel<double>(contact.overlap, {contact.normal.x, contact.normal.y, contact.normal.z},
                             {contact.relative_velocity.x, contact.relative_velocity.y, contact.relative_velocity.z},
                             contact.effective_radius, contact.effective_mass,
                             is_bonded(history) ? history.break_overlap : 0.0, force, history.tangential_stiffness,
                             time_step)
            .total;
    history.tangential_force = {force.x, force.y, force.z};
    return {total.x, total.y, total.z};
  }

  /// The elastic force for the stress tensor, from the overlap and the stored history.
  [[nodiscard]] ElasticForce elastic_force(double overlap, double effective_radius, const History& history) const {
    return {normal_force(overlap, effective_radius, history), history.tangential_force};
  }
};

}  // namespace triax
