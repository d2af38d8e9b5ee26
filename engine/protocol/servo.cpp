#include "engine/protocol/servo.h"

#include <algorithm>
#include <cmath>

namespace triax {

Vec3 CellServo::update(const Vec3& stress, const Vec3& stiffness, double time_step) {
  Vec3 rates;
  const double cap = settings_.max_strain_rate;
  for (int k = 0; k < 3; ++k) {
    const AxisControl& axis = axes_[k];
    if (axis.mode == AxisControl::Mode::strain_rate) {
      rates[k] = axis.target;
      continue;
    }
    const double error = axis.target - stress[k];  // > 0: too little compression
    double command;
    if (stiffness[k] > 0.0) {
      double corrected = error;
      if (settings_.integral_time > 0.0) {
        integral_[k] += error * time_step;
        // Anti-windup: the integral never asks for more than the cap on its own.
        const double limit = cap * stiffness[k] * time_step / settings_.gain * settings_.integral_time;
        integral_[k] = std::clamp(integral_[k], -limit, limit);
        corrected += integral_[k] / settings_.integral_time;
      }
      command = settings_.gain * corrected / (stiffness[k] * time_step);
    } else {
      command = error > 0.0 ? cap : (error < 0.0 ? -cap : 0.0);  // no contacts: move at the cap
    }
    rates[k] = std::clamp(command, -cap, cap);
  }
  return rates;
}

double strain_rate_for_inertial_number(double inertial_number, double mean_stress, double density,
                                       double mean_diameter) {
  return inertial_number * std::sqrt(std::max(mean_stress, 0.0) / density) / mean_diameter;
}

}  // namespace triax
