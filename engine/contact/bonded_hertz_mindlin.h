#pragma once
// The bonded contact law (docs/model.md#cement-bond): a pair is Hertz → bonded → broken. Its
// normal slot is Hertz for unbonded pairs and the modified JKR bond for bonded ones; both feed the
// one Mindlin–Thornton tangential-and-damping part HertzMindlin uses, with the sliding limit the
// pair's state gives (sliding_limit()). A pair in state hertz or broken computes exactly
// HertzMindlin (the same operations, the same bits).
//
// On lanes the pair's state is read from one double: `break_overlap` < 0 exactly while the bond
// holds (and until the loop has collected its break), so unbonded lanes execute HertzMindlin's
// operations, bonded lanes take the JKR branch (skipped when no lane of the batch is bonded), and
// a lane whose bond was pulled past α_break is marked broken by mark_broken_lanes().
#include <array>
#include <cstddef>
#include <cstdint>

#include "engine/contact/bond_break.h"
#include "engine/contact/contact_kinematics.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/contact/hertz_normal.h"
#include "engine/contact/jkr_bond.h"
#include "engine/contact/mindlin_thornton_damping.h"
#include "engine/core/lane_records.h"
#include "engine/core/lanes.h"
#include "engine/material/material.h"

namespace triax {

/// Lifecycle of a pair under the bonded law (docs/model.md#cement-bond). Zero (hertz) for a new pair.
enum class BondState : std::uint8_t { hertz, bonded, broken };

/// The Coulomb cap of a bonded pair's tangential force (docs/model.md#tangential-force).
enum class BondedSlidingLimit : std::uint8_t {
  paper,     ///< |Ft| ≤ μ max(Fn, 0), Fn the JKR force: a bonded pair in tension carries no Ft (the paper's eq. 5)
  adhesive,  ///< |Ft| ≤ μ (Fn + 2 Fnc): Thornton & Yin's adhesive cap
};

/// "paper" or "adhesive", as in a case file
constexpr const char* to_string(BondedSlidingLimit limit) {
  return limit == BondedSlidingLimit::paper ? "paper" : "adhesive";
}

struct BondedHertzMindlin {
  struct Params {
    double effective_modulus;                                   ///< E*, Pa
    double effective_shear_modulus;                             ///< G*, Pa
    double friction;                                            ///< Coulomb coefficient μ, dimensionless
    double damping;                                             ///< β of docs/model.md#damping, dimensionless
    double bond_strength;                                       ///< work of adhesion Γ, J/m² (> 0 for bonds to form)
    BondedSlidingLimit sliding = BondedSlidingLimit::adhesive;  ///< the cap of a bonded pair's Ft

    static Params from(const Material& material, double friction, double damping, double bond_strength,
                       BondedSlidingLimit sliding = BondedSlidingLimit::adhesive) {
      return {
          material.effective_modulus(), material.effective_shear_modulus(), friction, damping, bond_strength, sliding};
    }
  };

  /// Per-contact history. Value-initialised (History{}) for a new pair: state hertz.
  struct History {
    Vec3 tangential_force;        ///< Ft on i, N; after a break, the last bonded Ft until clear_break
    double tangential_stiffness;  ///< kt at the last update, N/m
    double break_overlap;         ///< α_break of the bond, m (< 0), set by bond(); 0 when no bond holds
    BondState state;
    bool just_broke;  ///< set by the call that broke the bond; the loop collects, then clear_break
  };
  /// The history as numbers of one contact or of a batch (what evaluate() reads and updates).
  template <class Real>
  struct PairState {
    TangentialState<Real> tangential;
    Real break_overlap;  ///< α_break (m, < 0) of a bonded pair, 0 otherwise; never changed by evaluate()
  };
  /// Pairs can hold a bond: the loop tracks their reach and collects their breaks.
  static constexpr bool kHasBonds = true;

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
  /// True when the pair's bond broke and the loop has not collected it yet.
  static constexpr bool just_broke(const History& history) { return history.just_broke; }
  /// The loop has recorded the break: the separated pair forgets its tangential history and
  /// its bond.
  static void clear_break(History& history) {
    history.just_broke = false;
    history.tangential_force = Vec3{};
    history.tangential_stiffness = 0.0;
    history.break_overlap = 0.0;
  }

  explicit BondedHertzMindlin(const Params& p)
      : params(p),
        unbonded({p.effective_modulus, p.effective_shear_modulus, p.friction, p.damping}),
        bonded_slot(p.effective_modulus, p.bond_strength) {}

  Params params;
  /// The unbonded law of these parameters (set with them: the law is a value, never mutated).
  HertzMindlin unbonded;
  JkrNormal bonded_slot;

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

  /// The bonding event (docs/model.md#protocol, bonding): a touching Hertz pair (α > 0, m) becomes
  /// bonded; the new bond takes the JKR force at the current overlap (no offset), tangential
  /// history kept. Broken pairs never re-bond; Γ = 0 forms no bond. Returns true when a bond was
  /// formed.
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

  /// The sliding limit of a bonded pair (docs/model.md#tangential-force), N, from the JKR force Fn
  /// and the critical force Fnc: μ max(Fn, 0) (paper) or the adhesive cap μ (Fn + 2 Fnc).
  template <class Real>
  [[nodiscard]] Real sliding_limit(const JkrNormal::Contact<Real>& bond) const {
    if (params.sliding == BondedSlidingLimit::paper)
      return Real(params.friction) * maximum(bond.normal_force, Real(0.0));
    return Real(params.friction) * (bond.normal_force + Real(2.0) * bond.critical_force);
  }

  /// The evaluation over one contact (Real = double) or a SIMD batch (Real = LaneReal), for a
  /// pair that interacts (α > its α_break): unbonded lanes take the Hertz slot and μ Fn, bonded
  /// ones the JKR slot and sliding_limit(), into the same tangential-and-damping part. Updates
  /// Ft and kt; returns the total force on i, the elastic Fn, and for the servo the Hertz
  /// kn = 2 E* sqrt(R* α) where α > 0.
  template <class Real>
  ContactForce<Real> evaluate(const ContactGeometry<Real>& contact, PairState<Real>& state, double time_step) const {
    const Real zero(0.0);
    const auto bonded = state.break_overlap < zero;
    const NormalContact<Real> hertz_contact = unbonded.normal_slot.at(contact);  // NaN when apart
    NormalContact<Real> normal{hertz_contact.contact_radius, hertz_contact.normal_stiffness, hertz_contact.normal_force,
                               select(contact.overlap > zero, hertz_contact.servo_stiffness, zero)};
    Real limit = unbonded.sliding_limit(hertz_contact);
    if (any_lane(bonded)) {
      const JkrNormal::Contact<Real> bond = bonded_slot.at(contact, state.break_overlap);
      normal.contact_radius = select(bonded, bond.contact_radius, normal.contact_radius);
      // kn = 2 E* a of the law's contact radius: the same bits as 2 E* select(a).
      normal.normal_stiffness =
          select(bonded, Real(2.0 * params.effective_modulus) * bond.contact_radius, normal.normal_stiffness);
      normal.normal_force = select(bonded, bond.normal_force, normal.normal_force);
      limit = select(bonded, sliding_limit(bond), limit);
    }
    return unbonded.tangential_and_damping.force(contact, normal, limit, state.tangential, time_step);
  }

  // ---- the history on lanes --------------------------------------------------------------------
  static constexpr int kHistoryDoubles = static_cast<int>(sizeof(History) / sizeof(double));
  static_assert(sizeof(History) % sizeof(double) == 0 &&
                offsetof(History, tangential_stiffness) == 3 * sizeof(double) &&
                offsetof(History, break_overlap) == 4 * sizeof(double));

  /// The states of pairs p0 + k (k < count; a partial batch repeats its last pair). A full batch
  /// reads Ft and kt with one 32-byte load per pair and a transpose (lane_records.h).
  [[gnu::always_inline]] static PairState<LaneReal> load_lanes(const History* history, std::size_t p0, int count) {
    const double* base = reinterpret_cast<const double*>(history + p0);
    if (count == kLanes) {
      std::array<const double*, kLanes> at;
      for (int k = 0; k < kLanes; ++k) at[k] = base + kHistoryDoubles * k;
      const std::array<LaneReal, 4> fields = load_transposed4(at);
      const LaneReal break_overlap([&](auto k) { return base[kHistoryDoubles * k + 4]; });
      return {{{fields[0], fields[1], fields[2]}, fields[3]}, break_overlap};
    }
    return {{{gather_strided(base, kHistoryDoubles, count, 0), gather_strided(base, kHistoryDoubles, count, 1),
              gather_strided(base, kHistoryDoubles, count, 2)},
             gather_strided(base, kHistoryDoubles, count, 3)},
            gather_strided(base, kHistoryDoubles, count, 4)};
  }
  /// The elastic tangential force Ft on i of a state, N.
  template <class Real>
  [[nodiscard]] static const Vec3Of<Real>& tangential_force(const PairState<Real>& state) {
    return state.tangential.force;
  }
  /// The overlap above which each lane's pair interacts (α_break while bonded, else 0), m.
  [[gnu::always_inline]] static LaneReal interaction_threshold(const PairState<LaneReal>& state) {
    return state.break_overlap;
  }
  /// The lanes whose bond is pulled past α_break at `overlap` (m): they break at this evaluation.
  [[gnu::always_inline]] static LaneMask breaking_lanes(const PairState<LaneReal>& state, const LaneReal& overlap) {
    return state.break_overlap < LaneReal(0.0) && !(overlap > state.break_overlap);
  }
  /// Writes the tangential states of pairs p0 + k (k < count); a lane that does not interact is
  /// stored separated (Ft = 0, kt = 0). The bond fields are left as they are.
  [[gnu::always_inline]] static void store_lanes(History* history, std::size_t p0, int count,
                                                 const PairState<LaneReal>& state, const LaneMask& interacting) {
    const LaneReal zero(0.0);
    const TangentialState<LaneReal>& t = state.tangential;
    const LaneReal x = select(interacting, t.force.x, zero), y = select(interacting, t.force.y, zero);
    const LaneReal z = select(interacting, t.force.z, zero), k = select(interacting, t.stiffness, zero);
    double* base = reinterpret_cast<double*>(history + p0);
    if (count == kLanes) {
      std::array<double*, kLanes> at;
      for (int lane = 0; lane < kLanes; ++lane) at[lane] = base + kHistoryDoubles * lane;
      store_transposed4(at, x, y, z, k);
      return;
    }
    store_strided<4>(base, kHistoryDoubles, count, {x, y, z, k});
  }
  /// The bonds of the `broke` lanes were pulled past α_break (docs/model.md#cement-bond): each pair
  /// becomes broken and keeps its last bonded Ft and kt (`loaded`, before this evaluation) for the
  /// loop to collect. Returns the number of bonds that broke.
  static std::int64_t mark_broken_lanes(History* history, std::size_t p0, const LaneMask& broke,
                                        const PairState<LaneReal>& loaded) {
    std::int64_t breaks = 0;
    for (int k = 0; k < kLanes; ++k) {
      if (!broke[k]) continue;
      History& h = history[p0 + static_cast<std::size_t>(k)];
      h.tangential_force = {loaded.tangential.force.x[k], loaded.tangential.force.y[k], loaded.tangential.force.z[k]};
      h.tangential_stiffness = loaded.tangential.stiffness[k];
      separate(h);
      ++breaks;
    }
    return breaks;
  }
  /// The break of a pair whose bond broke (just_broke), of effective radius R* (m): its forces and
  /// overlap (the loop adds the step and the particles). At the break point the JKR force is at
  /// its tensile extreme, −Fnc (docs/model.md#cement-bond).
  [[nodiscard]] BondBreak broken_bond(const History& history, double effective_radius) const {
    BondBreak report;
    report.normal_force = -jkr(effective_radius).critical_force();
    report.tangential_force = norm(history.tangential_force);
    report.overlap = history.break_overlap;
    return report;
  }

  // ---- one contact -----------------------------------------------------------------------------
  /// Total (elastic + damping) force on i; updates the history (a bond pulled past α_break breaks).
  /// `time_step` in s.
  [[nodiscard]] Vec3 force_on_first(const ContactKinematics& contact, History& history, double time_step) const {
    if (!interacts(contact.overlap, history)) {
      separate(history);  // a bond breaks; a Hertz or broken pair is apart: no force
      return Vec3{};
    }
    PairState<double> state{{of_vec3(history.tangential_force), history.tangential_stiffness},
                            is_bonded(history) ? history.break_overlap : 0.0};
    const Vec3Of<double> total = evaluate<double>(geometry_of(contact), state, time_step).total;
    history.tangential_force = to_vec3(state.tangential.force);
    history.tangential_stiffness = state.tangential.stiffness;
    return to_vec3(total);
  }

  /// The elastic force for the stress tensor, from the overlap and the stored history.
  [[nodiscard]] ElasticForce elastic_force(double overlap, double effective_radius, const History& history) const {
    return {normal_force(overlap, effective_radius, history), history.tangential_force};
  }
};

}  // namespace triax
