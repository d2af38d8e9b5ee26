#pragma once
// Hertz normal force (MODEL.md §3.1), Mindlin tangential stiffness with Thornton's
// loading/unloading rule and a Coulomb cap (§3.2), viscous damping kept out of the stored
// forces (§3.3). A small value type templated into the force loop.
#include <cmath>

#include "engine/contact/contact_kinematics.h"
#include "engine/material/material.h"

namespace triax {

/// Tangential part shared by the Hertz and the bonded laws: rotate the stored force into the
/// current contact plane, Thornton's scaling on unloading, Mindlin increment, Coulomb cap.
/// `tangential_force` (N) and `previous_stiffness` (N/m) are the contact's history.
/// Returns the tangential relative velocity (m/s) for the damping term.
inline Vec3 update_tangential_force(Vec3& tangential_force, double& previous_stiffness,
                                    double stiffness, double sliding_limit,
                                    const ContactKinematics& contact, double time_step) {
  const Vec3& n = contact.normal;
  Vec3 force = tangential_force;
  const double magnitude2 = norm2(force);
  if (magnitude2 > 0.0) {
    // MODEL.md §3.2: remove the normal component and restore the magnitude.
    force -= n * dot(force, n);
    const double projected2 = norm2(force);
    if (projected2 > 0.0) force *= std::sqrt(magnitude2 / projected2);
    // Thornton: unloading (ΔFn < 0 ⇔ the contact radius, hence kt, shrank) scales the force.
    if (stiffness < previous_stiffness) force *= stiffness / previous_stiffness;
  }
  const double normal_speed = dot(contact.relative_velocity, n);
  const Vec3 tangential_velocity = contact.relative_velocity - n * normal_speed;
  force += tangential_velocity * (stiffness * time_step);
  const double limit = sliding_limit > 0.0 ? sliding_limit : 0.0;
  const double updated2 = norm2(force);
  if (updated2 >= limit * limit) force = updated2 > 0.0 ? force * (limit / std::sqrt(updated2)) : Vec3{};
  tangential_force = force;
  previous_stiffness = stiffness;
  return tangential_velocity;
}

struct HertzMindlin {
  struct Params {
    double effective_modulus;        ///< E*, Pa
    double effective_shear_modulus;  ///< G*, Pa
    double friction;                 ///< Coulomb coefficient μ, dimensionless
    double damping;                  ///< β of MODEL.md §3.3, dimensionless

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

  Params params;

  /// Hertz force Fn = (4/3) E* sqrt(R*) α^(3/2), N (MODEL.md eq. 3.1)
  [[nodiscard]] double normal_force(double overlap, double effective_radius) const {
    if (overlap <= 0.0) return 0.0;
    const double contact_radius = std::sqrt(effective_radius * overlap);
    return 4.0 / 3.0 * params.effective_modulus * contact_radius * overlap;
  }

  /// Total (elastic + damping) force on i; updates the history. `time_step` in s.
  [[nodiscard]] Vec3 force_on_first(const ContactKinematics& contact, History& history,
                                    double time_step) const {
    const double contact_radius = std::sqrt(contact.effective_radius * contact.overlap);
    const double normal_stiffness = 2.0 * params.effective_modulus * contact_radius;
    const double tangential_stiffness = 8.0 * params.effective_shear_modulus * contact_radius;
    const double normal_force = normal_stiffness * contact.overlap * (2.0 / 3.0);
    const Vec3 tangential_velocity =
        update_tangential_force(history.tangential_force, history.tangential_stiffness,
                                tangential_stiffness, params.friction * normal_force, contact, time_step);
    const double normal_speed = dot(contact.relative_velocity, contact.normal);
    // MODEL.md §3.3; sqrt(m* kt) = sqrt(m* kn) sqrt(kt/kn), kt/kn = 4 G*/E*.
    const double normal_damping =
        2.0 * params.damping * std::sqrt(contact.effective_mass * normal_stiffness);
    const double tangential_damping =
        normal_damping * std::sqrt(4.0 * params.effective_shear_modulus / params.effective_modulus);
    return contact.normal * (normal_damping * normal_speed - normal_force) +
           history.tangential_force + tangential_velocity * tangential_damping;
  }

  /// The elastic force for the stress tensor, from the overlap and the stored history.
  [[nodiscard]] ElasticForce elastic_force(double overlap, double effective_radius,
                                           const History& history) const {
    return {normal_force(overlap, effective_radius), history.tangential_force};
  }
};

}  // namespace triax
