#include "engine/protocol/stage_plan.h"

#include <algorithm>

namespace triax {
namespace {

/// Integral time of the servo in time steps (docs/servo.md).
constexpr double kIntegralSteps = 200.0;
/// Stage 2's Zm stationarity window in steadiness windows: 50 000 steps at paper fidelity.
constexpr std::int64_t kCoordinationWindows = 10;

std::array<AxisControl, 3> isotropic(double pressure) {
  return {AxisControl::stress(pressure), AxisControl::stress(pressure), AxisControl::stress(pressure)};
}

/// A stage that holds an isotropic `pressure` (Pa) until the state is steady there.
StagePlan isotropic_stage(const CaseDescription& d, StageId stage, double pressure, double friction) {
  StagePlan row;
  row.stage = stage;
  row.friction = friction;
  row.time_step = d.time_step();
  row.rotation = d.preparation_rotation;  // every stage before the shear (docs/model.md#rotation)
  row.axes = isotropic(pressure);
  row.servo = preparation_servo(d, pressure);
  row.stop.kind = StopRule::Kind::steady_at_pressure;
  row.stop.target_pressure = pressure;
  row.stop.window_steps = d.fidelity.equilibration_steps;
  row.stop.max_steps = d.fidelity.first_compression_max_steps;
  return row;
}

}  // namespace

ServoSettings preparation_servo(const CaseDescription& d, double pressure) {
  ServoSettings s;
  s.max_strain_rate = strain_rate_for_inertial_number(d.fidelity.preparation_inertial_number, pressure,
                                                      d.material.density, d.psd.mean_diameter());
  s.integral_time = kIntegralSteps * d.time_step();
  return s;
}

std::vector<StagePlan> plan_stages(const CaseDescription& d) {
  std::vector<StagePlan> plan;
  // docs/model.md#protocol, first compression: to 10 kPa with a mechanical coordination above 4, or
  // with Zm no longer changing where 4 is out of reach (docs/preparation.md#stage-2).
  StagePlan first = isotropic_stage(d, StageId::first_compression, d.first_pressure, d.generation_friction);
  first.stop.minimum_mechanical_coordination = 4.0;
  first.stop.coordination_window_steps = kCoordinationWindows * d.fidelity.equilibration_steps;
  first.stop.min_steps = d.fidelity.first_compression_min_steps;
  plan.push_back(first);

  // To the bonding pressure; the prepared sample is the state at its end (before the bonds).
  StagePlan to_bonding = isotropic_stage(d, StageId::compression_to_bonding, d.bonding_pressure, d.generation_friction);
  to_bonding.ends_preparation = true;
  to_bonding.trim = plan_trim(d);
  plan.push_back(to_bonding);

  // Friction reset and bonding at the bonding pressure, then re-equilibration there.
  StagePlan bonding = isotropic_stage(d, StageId::bonding, d.bonding_pressure, d.shear_friction);
  bonding.bonding_event_before = true;
  plan.push_back(bonding);

  plan.push_back(isotropic_stage(d, StageId::compression_to_confinement, d.confining_pressure, d.shear_friction));

  // docs/model.md#protocol, shear: a constant axial true strain rate, the lateral stresses held at σc.
  StagePlan shear;
  shear.stage = StageId::shear;
  shear.friction = d.shear_friction;
  shear.time_step = d.shear_time_step();
  shear.rotation = false;  // the paper's shear: rotations locked
  shear.axes = {AxisControl::stress(d.confining_pressure), AxisControl::stress(d.confining_pressure),
                AxisControl::strain_rate(d.fidelity.shear_strain_rate)};
  shear.servo = preparation_servo(d, d.confining_pressure);
  shear.servo.max_strain_rate = std::max(shear.servo.max_strain_rate, 10.0 * d.fidelity.shear_strain_rate);
  shear.stop.kind = StopRule::Kind::axial_strain;
  shear.stop.final_axial_strain = d.fidelity.final_axial_strain;
  shear.stop.stop_after_peak = d.fidelity.shear_stop == ShearStop::after_peak;
  shear.record_interval = d.shear_record_interval();  // a grid of strain
  shear.strain_origin_at_start = true;
  plan.push_back(shear);
  return plan;
}

}  // namespace triax
