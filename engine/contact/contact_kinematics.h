#pragma once
// What the force loop tells a contact law about one pair: geometry and relative motion.
// The loop owns periodic images and the affine field; laws never see the cell.
#include "engine/core/lanes.h"
#include "engine/core/vec3.h"

namespace triax {

struct ContactKinematics {
  double overlap;            ///< α = Ri + Rj − |l|, m (> 0 when pressed)
  Vec3 normal;               ///< unit vector from i to the nearest image of j
  Vec3 relative_velocity;    ///< (vj − vi)_fluct + D·l, m/s
  double effective_radius;   ///< R*, m
  double effective_mass;     ///< m*, kg
};

/// The elastic part of a contact force (what enters the stress tensor), on particle i.
struct ElasticForce {
  double normal;      ///< Fn, N, positive repulsive (acts on i along −n)
  Vec3 tangential;    ///< Ft on i, N, in the contact plane
};

/// What a contact kernel returns: the force for the dynamics, and the elastic normal part for
/// the stress and the servo.
template <class Real>
struct ContactForce {
  Vec3Of<Real> total;     ///< elastic + damping force on i, N
  Real normal_force;      ///< elastic Fn, N (positive repulsive)
  Real normal_stiffness;  ///< kn = dFn/dα, N/m
};

}  // namespace triax
