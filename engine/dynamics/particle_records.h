#pragma once
// The hot particle records of the force loop (docs/engine.md, state and loop): what the pair
// kernel gathers per particle, laid out as 32-byte records so that one never straddles two cache
// lines. Colder per-particle data (net force, inverse mass, original index) live beside them in
// their own arrays; the angular state of a rotating scene in a third record array.
#include "engine/core/vec3.h"

namespace triax {

struct alignas(32) PositionRadius {
  double x, y, z;  ///< scaled position, cell units
  double radius;   ///< m
};
struct alignas(32) VelocityMass {
  Vec3 velocity;  ///< fluctuating velocity, m/s
  double mass;    ///< kg
};
/// The angular state of a sphere of a scene whose rotations are free (Rotation::free): the pair
/// kernel gathers ω, the integrator reads 1/I.
struct alignas(32) SpinInertia {
  Vec3 angular_velocity;   ///< ω, rad/s
  double inverse_inertia;  ///< 1/I, 1/(kg·m²)
};
static_assert(sizeof(PositionRadius) == 4 * sizeof(double) && sizeof(VelocityMass) == 4 * sizeof(double) &&
              sizeof(SpinInertia) == 4 * sizeof(double));

}  // namespace triax
