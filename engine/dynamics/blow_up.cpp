#include "engine/dynamics/blow_up.h"

#include <fmt/format.h>

#include <string>

namespace triax {
namespace {

std::string time_step_advice(const BlowUpScene& scene) {
  return fmt::format(
      "Δt = {:.4g} s is too long for the stiffness of this scene, or the scene is unphysical "
      "(lower the time-step factor; docs/stability.md)",
      scene.time_step);
}

}  // namespace

void throw_overlap_blow_up(const BlowUpScene& scene) {
  const auto& position = scene.positions;
  const VerletList& list = *scene.list;
  const std::size_t n = position.size();
  double worst = -HUGE_VAL, worst_overlap = 0.0;
  std::size_t worst_i = 0, worst_j = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t p = list.row_begin(i); p < list.row_begin(i + 1); ++p) {
      const std::uint32_t j = list.second(p);
      const ImageShift& s = list.shift(p);
      const Vec3 d{position[j].x - position[i].x + s.x, position[j].y - position[i].y + s.y,
                   position[j].z - position[i].z + s.z};
      const double sum_radii = position[i].radius + position[j].radius;
      const double overlap = sum_radii - norm(hadamard(d, scene.edges));
      if (!std::isfinite(overlap))
        throw NumericalBlowUp(fmt::format(
            "numerical blow-up at step {}: the overlap of particles {} and {} is {} "
            "(a position is no longer finite); {}",
            scene.step, scene.original_index[i], scene.original_index[j], overlap, time_step_advice(scene)));
      if (overlap / sum_radii > worst) {
        worst = overlap / sum_radii;
        worst_overlap = overlap;
        worst_i = i;
        worst_j = j;
      }
    }
  }
  throw NumericalBlowUp(fmt::format(
      "numerical blow-up at step {}: overlap α/(Ri+Rj) = {:.4g} of particles {} and {} (α = {:.4g} m) is beyond "
      "the bound {:g}, where Hertz–JKR contact mechanics no longer holds; {}",
      scene.step, worst, scene.original_index[worst_i], scene.original_index[worst_j], worst_overlap,
      scene.bounds.overlap_ratio, time_step_advice(scene)));
}

void throw_step_blow_up(const BlowUpScene& scene) {
  const double dt = scene.time_step;
  double worst = -HUGE_VAL;
  std::size_t worst_i = 0;
  for (std::size_t i = 0; i < scene.velocities.size(); ++i) {
    const Vec3& v = scene.velocities[i].velocity;
    const PositionRadius& x = scene.positions[i];
    if (!std::isfinite(norm2(v)) || !std::isfinite(x.x + x.y + x.z))
      throw NumericalBlowUp(
          fmt::format("numerical blow-up at step {}: particle {} has a non-finite state "
                      "(velocity ({}, {}, {}) m/s, net force ({}, {}, {}) N); {}",
                      scene.step, scene.original_index[i], v.x, v.y, v.z, scene.forces[i].x, scene.forces[i].y,
                      scene.forces[i].z, time_step_advice(scene)));
    if (norm(v) * dt > worst) {
      worst = norm(v) * dt;
      worst_i = i;
    }
  }
  const double radius = scene.positions[worst_i].radius;
  const double ratio = scene.bounds.step_displacement_ratio;
  throw NumericalBlowUp(fmt::format(
      "numerical blow-up at step {}: particle {} moved {:.4g} of its radius in one step (|v′|Δt = {:.4g} m, "
      "R = {:.4g} m), beyond the bound {:g}·R_min = {:.4g} m: the fluctuating motion has run away; {}",
      scene.step, scene.original_index[worst_i], worst / radius, worst, radius, ratio, ratio * scene.min_radius,
      time_step_advice(scene)));
}

}  // namespace triax
