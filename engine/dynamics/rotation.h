#pragma once
// Whether the spheres of a scene rotate (docs/model.md#rotation): a compile-time policy of the
// force loop and the integrator. A scene with rotations locked compiles none of the angular
// state, the ω × r terms or the torques, and runs the same instructions as a scene without the
// policy; a free scene carries one angular velocity per sphere.
namespace triax {

enum class Rotation {
  locked,  ///< no angular state: the relative velocity at a contact is that of the centres
  free,    ///< solid spheres turn under the torques of their contact forces
};

/// Moment of inertia of a solid sphere about a diameter, I = (2/5) m r², kg·m²
/// (`mass` kg, `radius` m).
constexpr double sphere_moment_of_inertia(double mass, double radius) { return 0.4 * mass * radius * radius; }

}  // namespace triax
