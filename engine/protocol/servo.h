#pragma once
// Servo-control of the cell's principal true strain rates (docs/model.md#protocol), any mix of stress- and
// strain-controlled axes. Design and measurements: docs/servo.md.
//
// A stress-controlled axis k is driven by a proportional law on the contact stress measured at
// every step, scaled by the affine stiffness Mk = (1/V) Σ kn (n_k l_k)², the instantaneous
// dσk/dεk of the packing:
//     ε̇k = gain · (σ_target − σk) / (Mk · Δt)
// i.e. each step applies the fraction `gain` of the strain that would remove the error if the
// packing deformed affinely. The real (relaxed) stiffness is lower than Mk, so the loop is
// over-damped: it approaches the target from one side without oscillating. An integral term
// removes the steady lag when the target moves relative to the packing (shear). The rate is
// capped so the inertial number stays below the stated value.
#include <array>

#include "engine/core/vec3.h"

namespace triax {

struct AxisControl {
  enum class Mode { stress, strain_rate };
  Mode mode = Mode::stress;
  double target = 0.0;  ///< Pa for stress control (compression positive), 1/s for strain-rate control

  static AxisControl stress(double pascal) { return {Mode::stress, pascal}; }
  static AxisControl strain_rate(double per_second) { return {Mode::strain_rate, per_second}; }
};

struct ServoSettings {
  double gain = 0.05;             ///< fraction of the affine correction applied per step, dimensionless
  double integral_time = 0.0;     ///< integral time Ti, s (0 = proportional only)
  double max_strain_rate = 1e-3;  ///< cap on |ε̇| of a stress-controlled axis, 1/s
};

class CellServo {
 public:
  CellServo() = default;
  CellServo(std::array<AxisControl, 3> axes, ServoSettings settings) : axes_(axes), settings_(settings) {}

  /// New true strain rates (1/s, compression positive) from the contact stress (Pa) and the
  /// affine stiffness (Pa) of the last step; `time_step` in s.
  Vec3 update(const Vec3& stress, const Vec3& stiffness, double time_step);

  void set_axes(const std::array<AxisControl, 3>& axes) { axes_ = axes; }
  [[nodiscard]] const std::array<AxisControl, 3>& axes() const { return axes_; }
  [[nodiscard]] const ServoSettings& settings() const { return settings_; }
  void set_settings(const ServoSettings& settings) { settings_ = settings; }
  /// Accumulated integral of the relative error, s (part of a checkpoint).
  [[nodiscard]] const Vec3& integral() const { return integral_; }
  void set_integral(const Vec3& integral) { integral_ = integral; }
  void reset_integral() { integral_ = Vec3{}; }

 private:
  std::array<AxisControl, 3> axes_{};
  ServoSettings settings_;
  Vec3 integral_;
};

/// Strain-rate cap for an inertial number I at mean stress p (Pa): ε̇ = I sqrt(p/ρ) / d_mean.
double strain_rate_for_inertial_number(double inertial_number, double mean_stress, double density,
                                       double mean_diameter);

}  // namespace triax
