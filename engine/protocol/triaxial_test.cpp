#include "engine/protocol/triaxial_test.h"

#include <chrono>
#include <memory>

#include "engine/contact/hertz_mindlin.h"
#include "engine/contact/jkr_bond.h"
#include "engine/protocol/generation.h"

namespace triax {
namespace {

using Clock = std::chrono::steady_clock;

/// Integral time of the servo in time steps (docs/servo.md).
constexpr double kIntegralSteps = 200.0;

ServoSettings servo_settings(const CaseDescription& d, double pressure) {
  ServoSettings s;
  s.max_strain_rate = strain_rate_for_inertial_number(d.fidelity.preparation_inertial_number, pressure,
                                                      d.material.density, d.psd.mean_diameter());
  s.integral_time = kIntegralSteps * d.time_step();
  return s;
}

StopRule steady_rule(const CaseDescription& d, double pressure, double min_zm, std::int64_t min_steps,
                     std::int64_t max_steps) {
  StopRule rule;
  rule.kind = StopRule::Kind::steady_at_pressure;
  rule.target_pressure = pressure;
  rule.minimum_mechanical_coordination = min_zm;
  rule.window_steps = d.fidelity.equilibration_steps;
  rule.min_steps = min_steps;
  rule.max_steps = max_steps;
  return rule;
}

std::array<AxisControl, 3> isotropic(double pressure) {
  return {AxisControl::stress(pressure), AxisControl::stress(pressure), AxisControl::stress(pressure)};
}

/// Stages 4 (re-equilibration at the bonding pressure), 5 and 6 for the scene's law.
template <class Law, class Timed>
void finish_case(Simulation<Law>& sim, const CaseDescription& d, CellServo& servo, const StageHooks& hooks,
                 Timed&& timed) {
  const StrainOrigin none;
  timed(StageId::bonding, [&] {
    run_stage(sim, servo, d.material, StageId::bonding,
              steady_rule(d, d.bonding_pressure, 0.0, 0, d.fidelity.first_compression_max_steps), none, hooks);
  });
  servo = CellServo(isotropic(d.confining_pressure), servo_settings(d, d.confining_pressure));
  timed(StageId::compression_to_confinement, [&] {
    run_stage(sim, servo, d.material, StageId::compression_to_confinement,
              steady_rule(d, d.confining_pressure, 0.0, 0, d.fidelity.first_compression_max_steps), none, hooks);
  });
  const StrainOrigin origin{sim.cell().edges().z, sim.cell().volume()};
  ServoSettings shear_settings = servo_settings(d, d.confining_pressure);
  shear_settings.max_strain_rate = std::max(shear_settings.max_strain_rate, 10.0 * d.fidelity.shear_strain_rate);
  servo = CellServo({AxisControl::stress(d.confining_pressure), AxisControl::stress(d.confining_pressure),
                     AxisControl::strain_rate(d.fidelity.shear_strain_rate)},
                    shear_settings);
  const Vec3 rates = sim.cell().true_strain_rates();
  sim.set_true_strain_rates({rates.x, rates.y, d.fidelity.shear_strain_rate});
  StopRule shear_rule;
  shear_rule.kind = StopRule::Kind::axial_strain;
  shear_rule.final_axial_strain = d.fidelity.final_axial_strain;
  timed(StageId::shear, [&] {
    hooks.record(make_row(sim, d.material, StageId::shear, origin));
    run_stage(sim, servo, d.material, StageId::shear, shear_rule, origin, hooks);
  });
}

}  // namespace

CaseSummary summarize_shear(const std::vector<SeriesRow>& rows, double final_axial_strain) {
  CaseSummary s;
  std::vector<const SeriesRow*> shear;
  for (const SeriesRow& r : rows)
    if (r.stage == static_cast<int>(StageId::shear)) shear.push_back(&r);
  if (shear.empty()) return s;
  for (const SeriesRow* r : shear) {
    if (r->deviator_stress > s.peak_deviator_stress) {
      s.peak_deviator_stress = r->deviator_stress;
      s.peak_axial_strain = r->axial_strain;
      s.peak_mean_stress = r->mean_stress;
    }
  }
  // Critical state: the last 10% of strain (MODEL.md §7), with least-squares slopes.
  const double from = 0.9 * final_axial_strain;
  double n = 0, sx = 0, sp = 0, sq = 0, se = 0, sxx = 0, sxq = 0, sxe = 0;
  for (const SeriesRow* r : shear) {
    if (r->axial_strain < from) continue;
    n += 1;
    sx += r->axial_strain;
    sp += r->mean_stress;
    sq += r->deviator_stress;
    se += r->void_ratio;
    sxx += r->axial_strain * r->axial_strain;
    sxq += r->axial_strain * r->deviator_stress;
    sxe += r->axial_strain * r->void_ratio;
  }
  if (n > 0) {
    s.critical_mean_stress = sp / n;
    s.critical_deviator_stress = sq / n;
    s.critical_void_ratio = se / n;
    const double denominator = n * sxx - sx * sx;
    if (n > 1 && denominator > 0) {
      s.critical_q_slope = (n * sxq - sx * sq) / denominator;
      s.critical_e_slope = (n * sxe - sx * se) / denominator;
    }
  }
  s.void_ratio_start_of_shear = shear.front()->void_ratio;
  return s;
}

CaseSummary run_triaxial_test(const CaseDescription& d, const RunOptions& options, std::vector<SeriesRow>* rows_out) {
  std::vector<SeriesRow> rows;
  StageHooks hooks = options.hooks;
  const auto user_record = hooks.record;
  hooks.record = [&](const SeriesRow& row) {
    rows.push_back(row);
    if (user_record) user_record(row);
  };
  std::vector<double> stage_seconds(6, 0.0);
  auto timed = [&](StageId stage, auto&& work) {
    if (options.stage_started) options.stage_started(stage);
    const auto start = Clock::now();
    work();
    stage_seconds[static_cast<int>(stage) - 1] += std::chrono::duration<double>(Clock::now() - start).count();
  };

  Packing gas;
  timed(StageId::generation, [&] { gas = generate_gas(d); });

  SimulationConfig config;
  config.time_step = d.time_step();
  config.skin = 0.05 * d.psd.min_diameter();
  config.threads = options.threads;
  const double beta = d.damping_beta();
  Simulation<HertzMindlin> sim(gas, d.material, HertzMindlin{HertzMindlin::Params::from(d.material, d.generation_friction, beta)},
                               config);
  CellServo servo(isotropic(d.first_pressure), servo_settings(d, d.first_pressure));
  const StrainOrigin none;
  timed(StageId::first_compression, [&] {
    StopRule rule = steady_rule(d, d.first_pressure, 4.0, d.fidelity.first_compression_min_steps,
                                d.fidelity.first_compression_max_steps);
    run_stage(sim, servo, d.material, StageId::first_compression, rule, none, hooks);
  });
  servo = CellServo(isotropic(d.bonding_pressure), servo_settings(d, d.bonding_pressure));
  timed(StageId::compression_to_bonding, [&] {
    run_stage(sim, servo, d.material, StageId::compression_to_bonding,
              steady_rule(d, d.bonding_pressure, 0.0, 0, d.fidelity.first_compression_max_steps), none, hooks);
  });
  // Stage 4: friction reset, then the bonding event on every touching pair (Γ > 0).
  sim.set_law(HertzMindlin{HertzMindlin::Params::from(d.material, d.shear_friction, beta)});
  std::int64_t bonds_created = 0;
  std::int64_t bonds_broken = 0;
  std::int64_t total_steps = 0;
  if (d.bond_strength > 0.0) {
    const BondedHertzMindlin law{BondedHertzMindlin::Params::from(d.material, d.shear_friction, beta, d.bond_strength)};
    std::unique_ptr<Simulation<BondedHertzMindlin>> bonded;
    timed(StageId::bonding, [&] {
      bonded = std::make_unique<Simulation<BondedHertzMindlin>>(
          sim, law, [&](const HertzMindlin::History& h, double overlap, double effective_radius) {
            BondedHertzMindlin::History out{h.tangential_force, h.tangential_stiffness, 0.0, BondState::hertz, false};
            bonds_created += law.bond(out, overlap, effective_radius) ? 1 : 0;
            return out;
          });
    });
    finish_case(*bonded, d, servo, hooks, timed);
    bonds_broken = bonded->broken_bond_count();
    total_steps = bonded->step_count();
  } else {
    finish_case(sim, d, servo, hooks, timed);
    total_steps = sim.step_count();
  }
  CaseSummary summary = summarize_shear(rows, d.fidelity.final_axial_strain);
  summary.total_steps = total_steps;
  summary.bonds_created = bonds_created;
  summary.bonds_broken = bonds_broken;
  summary.stage_seconds = stage_seconds;
  if (rows_out) *rows_out = std::move(rows);
  return summary;
}

}  // namespace triax
