#pragma once
// The tangential-and-damping part every contact law shares: Mindlin's tangential stiffness with
// Thornton's loading/unloading rule and a Coulomb cap (docs/model.md#tangential-force), and the
// viscous damping kept out of the stored forces (docs/model.md#damping). A law's normal slot
// (Hertz, JKR) gives the contact radius a and the elastic normal force; the law chooses the
// sliding limit; this part does the rest. Written over a number type, so that a SIMD batch of
// contacts gets the same bits as one contact.
#include <cmath>

#include "engine/contact/contact_kinematics.h"
#include "engine/core/lanes.h"

namespace triax {

/// A pair's tangential history as numbers: one contact (Real = double) or a SIMD batch.
template <class Real>
struct TangentialState {
  Vec3Of<Real> force;  ///< Ft on i, N (in the contact plane of the last update)
  Real stiffness;      ///< kt at the last update, N/m
};

/// What a normal slot gives the tangential-and-damping part.
template <class Real>
struct NormalContact {
  Real contact_radius;    ///< a, m: kt = 8 G* a
  Real normal_stiffness;  ///< kn = 2 E* a, N/m, for the damping
  Real normal_force;      ///< elastic Fn, N (positive repulsive, negative tensile)
  Real servo_stiffness;   ///< the kn the servo reads (ContactForce::normal_stiffness), N/m
};

/// Rotates the stored force into the current contact plane keeping its magnitude, applies
/// Thornton's scaling on unloading (kt shrank ⇔ the contact radius shrank), adds the Mindlin
/// increment kt·Δδ and caps |Ft| at `sliding_limit` (N; ≤ 0 caps at zero). Branch-free so that it
/// runs on SIMD lanes; returns the tangential relative velocity (m/s).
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
  Vec3Of<double> force = of_vec3(tangential_force);
  const Vec3Of<double> tangential_velocity =
      update_tangential_force<double>(force, previous_stiffness, stiffness, sliding_limit, of_vec3(contact.normal),
                                      of_vec3(contact.relative_velocity), time_step);
  tangential_force = to_vec3(force);
  return to_vec3(tangential_velocity);
}

/// Mindlin–Thornton tangential force and viscous damping, for any normal slot.
class MindlinThorntonDamping {
 public:
  /// `effective_modulus` E* (Pa), `effective_shear_modulus` G* (Pa), `damping` β of
  /// docs/model.md#damping (dimensionless).
  MindlinThorntonDamping(double effective_modulus, double effective_shear_modulus, double damping)
      : effective_shear_modulus_(effective_shear_modulus),
        damping_(damping),
        tangential_damping_ratio_(std::sqrt(4.0 * effective_shear_modulus / effective_modulus)) {}

  /// sqrt(kt/kn) = sqrt(4 G*/E*)
  [[nodiscard]] double tangential_damping_ratio() const { return tangential_damping_ratio_; }

  /// Updates the tangential history with kt = 8 G* a capped at `sliding_limit` (N) and returns
  /// the total force on i: elastic normal and tangential plus the damping of the slot's kn.
  template <class Real>
  ContactForce<Real> force(const ContactGeometry<Real>& contact, const NormalContact<Real>& normal,
                           const Real& sliding_limit, TangentialState<Real>& tangential, double time_step) const {
    const Real& normal_stiffness = normal.normal_stiffness;
    const Real stiffness = Real(8.0 * effective_shear_modulus_) * normal.contact_radius;
    const Vec3Of<Real> tangential_velocity =
        update_tangential_force<Real>(tangential.force, tangential.stiffness, stiffness, sliding_limit, contact.normal,
                                      contact.relative_velocity, time_step);
    const Real normal_speed = dot(contact.relative_velocity, contact.normal);
    // docs/model.md#damping; sqrt(m* kt) = sqrt(m* kn) sqrt(kt/kn).
    const Real normal_damping = Real(2.0 * damping_) * square_root(contact.effective_mass * normal_stiffness);
    const Real tangential_damping = normal_damping * Real(tangential_damping_ratio_);
    return {contact.normal * (normal_damping * normal_speed - normal.normal_force) + tangential.force +
                tangential_velocity * tangential_damping,
            normal.normal_force, normal.servo_stiffness};
  }

 private:
  double effective_shear_modulus_;   ///< G*, Pa
  double damping_;                   ///< β, dimensionless
  double tangential_damping_ratio_;  ///< sqrt(kt/kn)
};

}  // namespace triax
