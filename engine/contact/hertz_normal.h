#pragma once
// The Hertz normal slot (docs/model.md#hertz-normal-force): the contact radius, the elastic normal
// force and its stiffness of two elastic spheres pressed by α. Written over a number type for the
// SIMD lanes.
#include <cmath>

#include "engine/contact/contact_kinematics.h"
#include "engine/contact/mindlin_thornton_damping.h"
#include "engine/core/lanes.h"

namespace triax {

class HertzNormal {
 public:
  /// `effective_modulus` E*, Pa
  explicit HertzNormal(double effective_modulus) : effective_modulus_(effective_modulus) {}

  /// a = sqrt(R* α), Fn = (4/3) E* a α = kn α · 2/3 with kn = 2 E* a (docs/model.md eq. hertz-force);
  /// the servo reads kn. NaN where α < 0 (the caller masks pairs apart).
  template <class Real>
  [[nodiscard]] NormalContact<Real> at(const ContactGeometry<Real>& contact) const {
    const Real contact_radius = square_root(contact.effective_radius * contact.overlap);
    const Real normal_stiffness = Real(2.0 * effective_modulus_) * contact_radius;
    return {contact_radius, normal_stiffness, normal_stiffness * contact.overlap * Real(2.0 / 3.0), normal_stiffness};
  }

  /// Fn = (4/3) E* sqrt(R*) α^(3/2) for `overlap` α (m) and `effective_radius` R* (m), 0 when apart, N.
  [[nodiscard]] double normal_force(double overlap, double effective_radius) const {
    if (overlap <= 0.0) return 0.0;
    const double contact_radius = std::sqrt(effective_radius * overlap);
    return 4.0 / 3.0 * effective_modulus_ * contact_radius * overlap;
  }

 private:
  double effective_modulus_;  ///< E*, Pa
};

}  // namespace triax
