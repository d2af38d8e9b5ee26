#include "engine/protocol/triaxial_test.h"

#include <chrono>
#include <limits>
#include <memory>

#include <fmt/format.h>

#include "engine/contact/hertz_mindlin.h"
#include "engine/contact/jkr_bond.h"
#include "engine/io/checkpoint_file.h"
#include "engine/io/checkpoint_state.h"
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

std::array<AxisControl, 3> isotropic(double pressure) {
  return {AxisControl::stress(pressure), AxisControl::stress(pressure), AxisControl::stress(pressure)};
}

/// Where the run is, besides the scene and the stage cursor: saved in checkpoints.
struct RunProgress {
  int stage = static_cast<int>(StageId::first_compression);
  std::uint8_t bonding_done = 0;  ///< the bonding event has happened (the scene may be bonded)
  std::uint8_t bonded_scene = 0;  ///< the scene runs the bonded law
  std::int64_t bonds_created = 0;
  double origin_axial_edge = 0.0;  ///< Lz0 of the shear, m
  double origin_volume = 0.0;      ///< V0 of the shear, m³
  double stage_seconds[6] = {0, 0, 0, 0, 0, 0};
  Vec3 servo_integral;
};

/// Everything the stages of one run share.
struct Run {
  const CaseDescription& d;
  const RunOptions& options;
  RunProgress progress;
  StageCursor cursor;
  std::vector<SeriesRow> rows;
  StageHooks hooks;
  CellServo servo;

  Run(const CaseDescription& description, const RunOptions& run_options)
      : d(description), options(run_options), hooks(run_options.hooks) {
    const auto user_record = options.hooks.record;
    hooks.record = [this, user_record](const SeriesRow& row) {
      rows.push_back(row);
      if (user_record) user_record(row);
    };
  }

  [[nodiscard]] StageId stage() const { return static_cast<StageId>(progress.stage); }
  [[nodiscard]] double beta() const { return d.damping_beta(); }
  [[nodiscard]] double friction() const {
    return progress.stage >= static_cast<int>(StageId::bonding) ? d.shear_friction : d.generation_friction;
  }
  [[nodiscard]] StrainOrigin origin() const { return {progress.origin_axial_edge, progress.origin_volume}; }

  /// The servo of the current stage (targets and settings follow from the stage; the integral
  /// is state).
  void configure_servo() {
    switch (stage()) {
      case StageId::generation:
      case StageId::first_compression:
        servo = CellServo(isotropic(d.first_pressure), servo_settings(d, d.first_pressure));
        break;
      case StageId::compression_to_bonding:
      case StageId::bonding:
        servo = CellServo(isotropic(d.bonding_pressure), servo_settings(d, d.bonding_pressure));
        break;
      case StageId::compression_to_confinement:
        servo = CellServo(isotropic(d.confining_pressure), servo_settings(d, d.confining_pressure));
        break;
      case StageId::shear: {
        ServoSettings settings = servo_settings(d, d.confining_pressure);
        settings.max_strain_rate = std::max(settings.max_strain_rate, 10.0 * d.fidelity.shear_strain_rate);
        servo = CellServo({AxisControl::stress(d.confining_pressure), AxisControl::stress(d.confining_pressure),
                           AxisControl::strain_rate(d.fidelity.shear_strain_rate)},
                          settings);
        break;
      }
    }
    servo.set_integral(progress.servo_integral);
  }

  StopRule rule() const {
    StopRule rule;
    if (stage() == StageId::shear) {
      rule.kind = StopRule::Kind::axial_strain;
      rule.final_axial_strain = d.fidelity.final_axial_strain;
      rule.stop_after_peak = d.fidelity.shear_stop == ShearStop::after_peak;
      return rule;
    }
    rule.kind = StopRule::Kind::steady_at_pressure;
    rule.window_steps = d.fidelity.equilibration_steps;
    rule.max_steps = d.fidelity.first_compression_max_steps;
    if (stage() == StageId::first_compression) {
      rule.target_pressure = d.first_pressure;
      rule.minimum_mechanical_coordination = 4.0;  // docs/model.md#protocol, first compression
      rule.min_steps = d.fidelity.first_compression_min_steps;
    } else if (stage() == StageId::compression_to_confinement) {
      rule.target_pressure = d.confining_pressure;
    } else {
      rule.target_pressure = d.bonding_pressure;
    }
    return rule;
  }

  /// Saves the run to `path` (atomically).
  template <class Law>
  void save(const std::filesystem::path& path, const Simulation<Law>& sim) {
    progress.servo_integral = servo.integral();
    CheckpointWriter writer;
    writer.put_string("case", d.case_canonical_text());
    writer.put_string("preparation", d.preparation_canonical_text());
    writer.put_value("progress", progress);
    writer.put_value("cursor.steps", cursor.steps);
    writer.put("cursor.window", cursor.window);
    writer.put_value("cursor.next_snapshot", cursor.next_snapshot);
    writer.put_value("cursor.warned_inertial", static_cast<std::uint8_t>(cursor.warned_inertial));
    writer.put("rows", rows);
    put_state(writer, "scene", sim.state());
    writer.commit(path);
  }

  template <class Law>
  void checkpoint(const Simulation<Law>& sim) {
    if (!options.checkpoint_path.empty()) save(options.checkpoint_path, sim);
  }

  /// Runs the current stage to its end and moves to the next one.
  template <class Law>
  void run_current_stage(Simulation<Law>& sim) {
    if (options.stage_started) options.stage_started(stage());
    configure_servo();
    StageHooks stage_hooks = hooks;
    if (stage() == StageId::shear) stage_hooks.record_interval = d.shear_record_interval();  // a grid of strain
    if (!options.checkpoint_path.empty() && options.checkpoint_interval > 0) {
      stage_hooks.checkpoint_interval = options.checkpoint_interval;
      stage_hooks.checkpoint = [&](const StageCursor&) {
        add_time();
        checkpoint(sim);
      };
    }
    stage_started_at = Clock::now();
    if (stage() == StageId::shear && cursor.steps == 0) {
      const SeriesRow start = make_row(sim, d.material, stage(), origin());
      hooks.record(start);
      cursor.peak_watch.add(start.axial_strain, start.deviator_stress);  // the rule sees every shear row
    }
    run_stage(sim, servo, d.material, stage(), rule(), origin(), stage_hooks, cursor);
    add_time();
    servo.reset_integral();
    progress.servo_integral = Vec3{};
    cursor = StageCursor{};
    ++progress.stage;
  }

  void add_time() {
    const auto now = Clock::now();
    progress.stage_seconds[progress.stage - 1] += std::chrono::duration<double>(now - stage_started_at).count();
    stage_started_at = now;
  }

  /// Stages from 4's re-equilibration (after the bonding event) to the end of the shear.
  template <class Law>
  void finish(Simulation<Law>& sim) {
    while (stage() <= StageId::shear) {
      if (stage() == StageId::shear && progress.origin_axial_edge == 0.0) {
        progress.origin_axial_edge = sim.cell().edges().z;
        progress.origin_volume = sim.cell().volume();
        const Vec3 rates = sim.cell().true_strain_rates();
        sim.set_true_strain_rates({rates.x, rates.y, d.fidelity.shear_strain_rate});
      }
      run_current_stage(sim);
      checkpoint(sim);
    }
  }

  Clock::time_point stage_started_at = Clock::now();
};

template <class History>
SimulationState<History> load(const CheckpointReader& reader, Run& run, std::string_view expected_key,
                               const std::filesystem::path& path) {
  const std::string key = reader.get_string(expected_key == run.d.case_canonical_text() ? "case" : "preparation");
  if (key != expected_key)
    throw std::runtime_error(fmt::format("{}: the file belongs to another case (its parameters differ)", path.string()));
  run.progress = reader.get_value<RunProgress>("progress");
  run.cursor.steps = reader.get_value<std::int64_t>("cursor.steps");
  run.cursor.window = reader.get<StageCursor::Sample>("cursor.window");
  run.cursor.next_snapshot = reader.get_value<std::uint64_t>("cursor.next_snapshot");
  run.cursor.warned_inertial =
      reader.has("cursor.warned_inertial") && reader.get_value<std::uint8_t>("cursor.warned_inertial") != 0;
  run.rows = reader.get<SeriesRow>("rows");
  // The peak rule's state is a function of the shear rows recorded so far: feed them again.
  for (const SeriesRow& row : run.rows)
    if (row.stage == static_cast<int>(StageId::shear)) run.cursor.peak_watch.add(row.axial_strain, row.deviator_stress);
  return get_state<History>(reader, "scene");
}

SimulationConfig scene_config(const CaseDescription& d, int threads) {
  SimulationConfig config;
  config.time_step = d.time_step();
  config.skin = d.neighbour_skin();
  config.candidate_skin = kCandidateSkinRatio * config.skin;  // same bits as without (docs/performance.md)
  config.threads = threads;
  return config;
}

}  // namespace

CaseSummary summarize_shear(const std::vector<SeriesRow>& rows, double final_axial_strain) {
  CaseSummary s;
  std::vector<const SeriesRow*> shear;
  for (const SeriesRow& r : rows)
    if (r.stage == static_cast<int>(StageId::shear)) shear.push_back(&r);
  if (shear.empty()) return s;
  const SeriesRow* peak = shear.front();
  for (const SeriesRow* r : shear)
    if (r->deviator_stress > peak->deviator_stress) peak = r;
  s.peak_deviator_stress = peak->deviator_stress;
  s.peak_axial_strain = peak->axial_strain;
  s.peak_mean_stress = peak->mean_stress;
  s.void_ratio_start_of_shear = shear.front()->void_ratio;
  s.shear_steps = shear.back()->step - shear.front()->step;
  s.shear_end_strain = shear.back()->axial_strain;
  // The stage records its last row where it ends; a shear ended before final_axial_strain
  // (docs/early-stop.md) has no end window, and no critical state rather than one averaged over
  // part of a window.
  s.reached_final_strain = shear.back()->axial_strain >= final_axial_strain;
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  if (!s.reached_final_strain) {
    s.critical_mean_stress = s.critical_deviator_stress = s.critical_void_ratio = nan;
    s.critical_q_slope = s.critical_e_slope = nan;
    return s;
  }
  // Critical state: the last 10% of strain (docs/model.md#analysis), with least-squares slopes.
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
  return s;
}

CaseSummary run_triaxial_test(const CaseDescription& d, const RunOptions& options, std::vector<SeriesRow>* rows_out) {
  Run run(d, options);
  const SimulationConfig config = scene_config(d, options.threads);
  const auto hertz_law = [&] { return HertzMindlin{HertzMindlin::Params::from(d.material, run.friction(), run.beta())}; };
  const BondedHertzMindlin bonded_law{
      BondedHertzMindlin::Params::from(d.material, d.shear_friction, d.damping_beta(), d.bond_strength)};
  std::unique_ptr<Simulation<HertzMindlin>> hertz;
  std::unique_ptr<Simulation<BondedHertzMindlin>> bonded;

  const auto exists = [](const std::filesystem::path& p) { return !p.empty() && std::filesystem::exists(p); };
  if (exists(options.checkpoint_path)) {
    const CheckpointReader reader(options.checkpoint_path);
    // (The law is built after load(): its friction depends on the stage the checkpoint is in.)
    if (reader.get_value<RunProgress>("progress").bonded_scene) {
      auto state = load<BondedHertzMindlin::History>(reader, run, d.case_canonical_text(), options.checkpoint_path);
      bonded = std::make_unique<Simulation<BondedHertzMindlin>>(state, bonded_law, config);
    } else {
      auto state = load<HertzMindlin::History>(reader, run, d.case_canonical_text(), options.checkpoint_path);
      hertz = std::make_unique<Simulation<HertzMindlin>>(state, hertz_law(), config);
    }
  } else if (exists(options.prepared_sample_path)) {
    const CheckpointReader reader(options.prepared_sample_path);
    auto state = load<HertzMindlin::History>(reader, run, d.preparation_canonical_text(), options.prepared_sample_path);
    hertz = std::make_unique<Simulation<HertzMindlin>>(state, hertz_law(), config);
  } else {
    if (options.stage_started) options.stage_started(StageId::generation);
    const auto start = Clock::now();
    const Packing gas = generate_gas(d);
    run.progress.stage_seconds[0] = std::chrono::duration<double>(Clock::now() - start).count();
    hertz = std::make_unique<Simulation<HertzMindlin>>(gas, d.material, hertz_law(), config);
  }
  if ((hertz && hertz->step_count() > 0) || bonded) {
    if (options.resumed) options.resumed(hertz ? hertz->step_count() : bonded->step_count());
  }

  if (hertz) {
    // Stages 2 and 3 with the generation friction.
    while (run.stage() < StageId::bonding) {
      hertz->set_law(hertz_law());
      run.run_current_stage(*hertz);
      if (run.stage() == StageId::bonding) {
        // docs/model.md#protocol, bonding: friction reset, then this is the prepared sample every Γ and σc
        // of this preparation can start from.
        hertz->set_law(hertz_law());
        if (!options.prepared_sample_path.empty() && !exists(options.prepared_sample_path))
          run.save(options.prepared_sample_path, *hertz);
      }
      run.checkpoint(*hertz);
    }
    hertz->set_law(hertz_law());
    if (options.stop_after_preparation) {
      CaseSummary summary;
      summary.total_steps = hertz->step_count();
      summary.stage_seconds.assign(run.progress.stage_seconds, run.progress.stage_seconds + 6);
      if (rows_out) *rows_out = run.rows;
      return summary;
    }
    if (!run.progress.bonding_done) {
      run.progress.bonding_done = 1;
      if (d.bond_strength > 0.0) {
        const auto start = Clock::now();
        std::int64_t created = 0;
        bonded = std::make_unique<Simulation<BondedHertzMindlin>>(
            *hertz, bonded_law, [&](const HertzMindlin::History& h, double overlap, double effective_radius) {
              bool bonded_now = false;
              const auto out = BondedHertzMindlin::from_hertz(h, bonded_law, overlap, effective_radius, bonded_now);
              created += bonded_now ? 1 : 0;
              return out;
            });
        run.progress.bonds_created = created;
        run.progress.bonded_scene = 1;
        run.progress.stage_seconds[static_cast<int>(StageId::bonding) - 1] +=
            std::chrono::duration<double>(Clock::now() - start).count();
        hertz.reset();
        run.checkpoint(*bonded);
      }
    }
  }
  std::int64_t total_steps = 0;
  std::int64_t broken = 0;
  if (bonded) {
    run.finish(*bonded);
    total_steps = bonded->step_count();
    broken = bonded->broken_bond_count();
  } else {
    run.finish(*hertz);
    total_steps = hertz->step_count();
  }
  CaseSummary summary = summarize_shear(run.rows, d.fidelity.final_axial_strain);
  summary.total_steps = total_steps;
  summary.bonds_created = run.progress.bonds_created;
  summary.bonds_broken = broken;
  summary.stage_seconds.assign(run.progress.stage_seconds, run.progress.stage_seconds + 6);
  if (rows_out) *rows_out = std::move(run.rows);
  return summary;
}

}  // namespace triax
