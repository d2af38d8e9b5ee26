#pragma once
// What the force loop tells a contact law about one pair (geometry and relative motion) and what a
// law's evaluation returns. The loop owns periodic images and the affine field; laws never see the
// cell.
#include "engine/core/lanes.h"
#include "engine/core/vec3.h"

namespace triax {

struct ContactKinematics {
  double overlap;           ///< α = Ri + Rj − |l|, m (> 0 when pressed)
  Vec3 normal;              ///< unit vector from i to the nearest image of j
  Vec3 relative_velocity;   ///< of j's surface relative to i's at the contact point, m/s (ContactGeometry)
  double effective_radius;  ///< R*, m
  double effective_mass;    ///< m*, kg
};

/// The geometry of one contact (Real = double) or of a SIMD batch of contacts (Real = LaneReal):
/// the one argument a law's evaluation takes besides its pair state and the time step.
template <class Real>
struct ContactGeometry {
  Real overlap;         ///< α = Ri + Rj − |l|, m (> 0 when pressed)
  Vec3Of<Real> normal;  ///< unit vector from i to the nearest image of j
  /// (vj − vi)_fluct + D·l, plus the spins' velocity at the contact point when the scene
  /// rotates (docs/model.md eq. contact-velocity), m/s
  Vec3Of<Real> relative_velocity;
  Real effective_radius;  ///< R*, m
  Real effective_mass;    ///< m*, kg
};

/// The geometry of one contact, as a law's evaluation takes it.
inline ContactGeometry<double> geometry_of(const ContactKinematics& contact) {
  return {contact.overlap,
          {contact.normal.x, contact.normal.y, contact.normal.z},
          {contact.relative_velocity.x, contact.relative_velocity.y, contact.relative_velocity.z},
          contact.effective_radius,
          contact.effective_mass};
}

/// The elastic part of a contact force (what enters the stress tensor), on particle i.
struct ElasticForce {
  double normal;    ///< Fn, N, positive repulsive (acts on i along −n)
  Vec3 tangential;  ///< Ft on i, N, in the contact plane
};

/// What a law's evaluation returns: the force for the dynamics, and the elastic normal part for
/// the stress and the servo (the elastic tangential part is the updated state's, tangential_force()).
template <class Real>
struct ContactForce {
  Vec3Of<Real> total;     ///< elastic + damping force on i, N
  Real normal_force;      ///< elastic Fn, N (positive repulsive)
  Real normal_stiffness;  ///< kn = dFn/dα, N/m
};

inline Vec3 to_vec3(const Vec3Of<double>& v) { return {v.x, v.y, v.z}; }
inline Vec3Of<double> of_vec3(const Vec3& v) { return {v.x, v.y, v.z}; }

}  // namespace triax
