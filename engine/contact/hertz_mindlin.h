#pragma once
// Hertz normal force (docs/model.md#hertz-normal-force), Mindlin tangential stiffness with Thornton's
// loading/unloading rule and a Coulomb cap (docs/model.md#tangential-force), viscous damping kept out of the stored
// forces (docs/model.md#damping). A small value type templated into the force loop; its kernel is written over a
// number type so the loop can evaluate a SIMD batch of contacts with the same bits as one.
#include <cmath>

#include "engine/contact/contact_kinematics.h"
#include "engine/core/lanes.h"
#include "engine/material/material.h"

namespace triax {

/// Tangential part shared by the Hertz and the bonded laws (docs/model.md#tangential-force): rotate the stored
/// force into the current contact plane keeping its magnitude, Thornton's scaling on unloading
/// (ΔFn < 0 ⇔ the contact radius, hence kt, shrank), Mindlin increment kt·Δδ, Coulomb cap.
/// Branch-free so that it runs on SIMD lanes; returns the tangential relative velocity (m/s).
template <class Real>
inline Vec3Of<Real> update_tangential_force(Vec3Of<Real>& tangential_force, Real& previous_stiffness,
                                            const Real& stiffness, const Real& sliding_limit,
                                            const Vec3Of<Real>& normal, const Vec3Of<Real>& relative_velocity,
                                            double time_step) {
  const Real zero(0.0), one(1.0);
  const Real magnitude2 = dot(tangential_force, tangential_force);
  Vec3Of<Real> force = tangential_force - normal * dot(tangential_force, normal);
  const Real projected2 = dot(force, force);
  const Real restore = select(projected2 > zero, square_root(magnitude2 / projected2), one);
  const Real unloading = select(stiffness < previous_stiffness, stiffness / previous_stiffness, one);
  force = force * (restore * unloading);
  const Real normal_speed = dot(relative_velocity, normal);
  const Vec3Of<Real> tangential_velocity = relative_velocity - normal * normal_speed;
  force = force + tangential_velocity * (stiffness * Real(time_step));
  const Real limit = select(sliding_limit > zero, sliding_limit, zero);
  const Real updated2 = dot(force, force);
  const Real cap = select(updated2 >= limit * limit, select(updated2 > zero, limit / square_root(updated2), zero), one);
  tangential_force = force * cap;
  previous_stiffness = stiffness;
  return tangential_velocity;
}

/// Scalar convenience form of the tangential update for one contact.
inline Vec3 update_tangential_force(Vec3& tangential_force, double& previous_stiffness, double stiffness,
                                    double sliding_limit, const ContactKinematics& contact, double time_step) {
  Vec3Of<double> force{tangential_force.x, tangential_force.y, tangential_force.z};
  const Vec3Of<double> tangential_velocity = update_tangential_force<double>(
      force, previous_stiffness, stiffness, sliding_limit, {contact.normal.x, contact.normal.y, contact.normal.z},
      {contact.relative_velocity.x, contact.relative_velocity.y, contact.relative_velocity.z}, time_step);
  tangential_force = {force.x, force.y, force.z};
  return {tangential_velocity.x, tangential_velocity.y, tangential_velocity.z};
}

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

  /// How far apart (m) a pair still interacts: touching only.
  static constexpr double reach(const History&) { return 0.0; }
  /// True when the pair interacts at `overlap` (m).
  static constexpr bool interacts(double overlap, const History&) { return overlap > 0.0; }
  /// The pair stopped touching: its tangential history is forgotten.
  static void separate(History& history) {
    if (history.tangential_stiffness != 0.0) history = History{};
  }

  explicit HertzMindlin(const Params& p)
      : params(p), tangential_damping_ratio(std::sqrt(4.0 * p.effective_shear_modulus / p.effective_modulus)) {}

  Params params;
  double tangential_damping_ratio;  ///< sqrt(kt/kn) = sqrt(4 G*/E*), derived from params

  /// Hertz force Fn = (4/3) E* sqrt(R*) α^(3/2), N (docs/model.md eq. hertz-force)
  [[nodiscard]] double normal_force(double overlap, double effective_radius) const {
    if (overlap <= 0.0) return 0.0;
    const double contact_radius = std::sqrt(effective_radius * overlap);
    return 4.0 / 3.0 * params.effective_modulus * contact_radius * overlap;
  }

  /// The kernel over one contact (Real = double) or a SIMD batch (Real = LaneReal). Updates the
  /// history (tangential force, stiffness) and returns the total force on i, N.
  template <class Real>
  ContactForce<Real> force_kernel(const Real& overlap, const Vec3Of<Real>& normal, const Vec3Of<Real>& relative_velocity,
                            const Real& effective_radius, const Real& effective_mass, Vec3Of<Real>& tangential_force,
                            Real& tangential_stiffness, double time_step) const {
    const Real contact_radius = square_root(effective_radius * overlap);
    const Real normal_stiffness = Real(2.0 * params.effective_modulus) * contact_radius;
    const Real stiffness = Real(8.0 * params.effective_shear_modulus) * contact_radius;
    const Real normal_force = normal_stiffness * overlap * Real(2.0 / 3.0);
    const Vec3Of<Real> tangential_velocity =
        update_tangential_force<Real>(tangential_force, tangential_stiffness, stiffness,
                                      Real(params.friction) * normal_force, normal, relative_velocity, time_step);
    const Real normal_speed = dot(relative_velocity, normal);
    // docs/model.md#damping; sqrt(m* kt) = sqrt(m* kn) sqrt(kt/kn).
    const Real normal_damping = Real(2.0 * params.damping) * square_root(effective_mass * normal_stiffness);
    const Real tangential_damping = normal_damping * Real(tangential_damping_ratio);
    return {normal * (normal_damping * normal_speed - normal_force) + tangential_force +
                tangential_velocity * tangential_damping,
            normal_force, normal_stiffness};
  }

  /// Total (elastic + damping) force on i for one touching contact; updates the history.
  [[nodiscard]] Vec3 force_on_first(const ContactKinematics& contact, History& history, double time_step) const {
    Vec3Of<double> force{history.tangential_force.x, history.tangential_force.y, history.tangential_force.z};
    const Vec3Of<double> total = force_kernel<double>(
        contact.overlap, {contact.normal.x, contact.normal.y, contact.normal.z},
        {contact.relative_velocity.x, contact.relative_velocity.y, contact.relative_velocity.z},
        contact.effective_radius, contact.effective_mass, force, history.tangential_stiffness, time_step).total;
    history.tangential_force = {force.x, force.y, force.z};
    return {total.x, total.y, total.z};
  }

  /// The elastic force for the stress tensor, from the overlap and the stored history.
  [[nodiscard]] ElasticForce elastic_force(double overlap, double effective_radius, const History& history) const {
    return {normal_force(overlap, effective_radius), history.tangential_force};
  }
};

}  // namespace triax
