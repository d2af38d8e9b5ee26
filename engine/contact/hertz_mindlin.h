#pragma once
// The contact law of unbonded spheres (docs/model.md#hertz-normal-force, #tangential-force,
// #damping): the Hertz normal slot with the shared Mindlin–Thornton tangential-and-damping part
// and the Coulomb cap μ Fn. A HOOMD-style evaluator: typed parameters, a per-pair history whose
// layout and lane loads and stores the law owns, and one evaluation from a contact's geometry and
// state to its force, templated into the force loop. Γ = 0 scenes run this law and carry no bond
// state.
#include <cmath>
#include <cstddef>

#include "engine/contact/contact_kinematics.h"
#include "engine/contact/hertz_normal.h"
#include "engine/contact/mindlin_thornton_damping.h"
#include "engine/core/lane_records.h"
#include "engine/core/lanes.h"
#include "engine/material/material.h"

namespace triax {

struct HertzMindlin {
  struct Params {
    double effective_modulus;        ///< E*, Pa
    double effective_shear_modulus;  ///< G*, Pa
    double friction;                 ///< Coulomb coefficient μ, dimensionless
    double damping;                  ///< β of docs/model.md#damping, dimensionless

    static Params from(const Material& material, double friction, double damping) {
      return {material.effective_modulus(), material.effective_shear_modulus(), friction, damping};
    }
  };

  /// Per-contact history; zero when the pair is not touching.
  struct History {
    Vec3 tangential_force;        ///< Ft on i, N (in the contact plane of the last update)
    double tangential_stiffness;  ///< kt at the last update, N/m
  };
  /// The history as numbers of one contact or of a batch (what evaluate() updates).
  template <class Real>
  using PairState = TangentialState<Real>;
  /// No pair of this law holds a bond: the loop neither tracks reach nor collects breaks.
  static constexpr bool kHasBonds = false;

  /// How far apart (m) a pair still interacts: touching only.
  static constexpr double reach(const History&) { return 0.0; }
  /// True when the pair interacts at `overlap` (m).
  static constexpr bool interacts(double overlap, const History&) { return overlap > 0.0; }
  /// The pair stopped touching: its tangential history is forgotten.
  static void separate(History& history) {
    if (history.tangential_stiffness != 0.0) history = History{};
  }

  explicit HertzMindlin(const Params& p)
      : params(p),
        normal_slot(p.effective_modulus),
        tangential_and_damping(p.effective_modulus, p.effective_shear_modulus, p.damping) {}

  Params params;
  HertzNormal normal_slot;
  MindlinThorntonDamping tangential_and_damping;

  /// Hertz force Fn = (4/3) E* sqrt(R*) α^(3/2), N (docs/model.md eq. hertz-force)
  [[nodiscard]] double normal_force(double overlap, double effective_radius) const {
    return normal_slot.normal_force(overlap, effective_radius);
  }
  /// The sliding limit of a contact: μ Fn, N.
  template <class Real>
  [[nodiscard]] Real sliding_limit(const NormalContact<Real>& normal) const {
    return Real(params.friction) * normal.normal_force;
  }

  /// The evaluation over one contact (Real = double) or a SIMD batch (Real = LaneReal) that
  /// touches (α > 0): updates the state and returns the total force on i, N.
  template <class Real>
  ContactForce<Real> evaluate(const ContactGeometry<Real>& contact, PairState<Real>& state, double time_step) const {
    const NormalContact<Real> normal = normal_slot.at(contact);
    return tangential_and_damping.force(contact, normal, sliding_limit(normal), state, time_step);
  }

  // ---- the history on lanes --------------------------------------------------------------------
  /// The states of pairs p0 + k (k < count; a partial batch repeats its last pair).
  [[gnu::always_inline]] static PairState<LaneReal> load_lanes(const History* history, std::size_t p0, int count) {
    static_assert(sizeof(History) == 4 * sizeof(double), "four doubles per history: Ft, kt");
    const auto fields = load_records4(reinterpret_cast<const double*>(history + p0), count);
    return {{fields[0], fields[1], fields[2]}, fields[3]};
  }
  /// The elastic tangential force Ft on i of a state, N.
  template <class Real>
  [[nodiscard]] static const Vec3Of<Real>& tangential_force(const PairState<Real>& state) {
    return state.force;
  }
  /// The overlap above which each lane's pair interacts, m.
  [[gnu::always_inline]] static LaneReal interaction_threshold(const PairState<LaneReal>&) { return LaneReal(0.0); }
  /// Writes the states of pairs p0 + k (k < count); a lane that does not interact is stored
  /// separated (zero).
  [[gnu::always_inline]] static void store_lanes(History* history, std::size_t p0, int count,
                                                 const PairState<LaneReal>& state, const LaneMask& interacting) {
    const LaneReal zero(0.0);
    const LaneReal x = select(interacting, state.force.x, zero), y = select(interacting, state.force.y, zero);
    const LaneReal z = select(interacting, state.force.z, zero), k = select(interacting, state.stiffness, zero);
    double* base = reinterpret_cast<double*>(history + p0);
    if (!store_records4(base, count, x, y, z, k)) store_strided<4>(base, 4, count, {x, y, z, k});
  }

  // ---- one contact -----------------------------------------------------------------------------
  /// Total (elastic + damping) force on i for one touching contact; updates the history.
  [[nodiscard]] Vec3 force_on_first(const ContactKinematics& contact, History& history, double time_step) const {
    PairState<double> state{of_vec3(history.tangential_force), history.tangential_stiffness};
    const Vec3Of<double> total = evaluate<double>(geometry_of(contact), state, time_step).total;
    history.tangential_force = to_vec3(state.force);
    history.tangential_stiffness = state.stiffness;
    return to_vec3(total);
  }

  /// The elastic force for the stress tensor, from the overlap and the stored history.
  [[nodiscard]] ElasticForce elastic_force(double overlap, double effective_radius, const History& history) const {
    return {normal_force(overlap, effective_radius), history.tangential_force};
  }
};

}  // namespace triax
