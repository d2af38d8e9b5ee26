#include "engine/protocol/triaxial_run.h"

#include <chrono>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <type_traits>
#include <utility>
#include <variant>

#include <fmt/format.h>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/core/content_hash.h"
#include "engine/io/checkpoint_file.h"
#include "engine/io/checkpoint_state.h"
#include "engine/io/packing_io.h"
#include "engine/protocol/generation.h"
#include "engine/protocol/stage_plan.h"

namespace triax {
namespace {

using Clock = std::chrono::steady_clock;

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
  /// Where the row with a friction trim is (docs/preparation.md): 0 its stop rule, 1 trimming,
  /// 2 re-equilibrating at the generation friction.
  int trim_phase = 0;
  double trim_friction = 0.0;  ///< μ of the trim's current interval
  PreparationResult preparation;
};

/// The scene of a run: Hertz until the bonding event bonds it (Γ > 0), bonded from then on; its
/// spheres rotate in the stages whose row asks for it (docs/model.md#rotation).
using Scene = std::variant<std::unique_ptr<Simulation<HertzMindlin>>, std::unique_ptr<Simulation<BondedHertzMindlin>>,
                           std::unique_ptr<Simulation<HertzMindlin, Rotation::free>>,
                           std::unique_ptr<Simulation<BondedHertzMindlin, Rotation::free>>>;

/// A new scene of `Law` from `source` (a packing and material, or a saved state), rotating or not.
template <class Law, class... Source>
Scene make_scene(bool rotates, Source&&... source) {
  if (rotates) return std::make_unique<Simulation<Law, Rotation::free>>(std::forward<Source>(source)...);
  return std::make_unique<Simulation<Law>>(std::forward<Source>(source)...);
}

/// The law of a stage of friction μ, for a scene of each law.
HertzMindlin law_of(const CaseDescription& d, double friction, const HertzMindlin*) {
  return HertzMindlin{HertzMindlin::Params::from(d.material, friction, d.damping_beta())};
}
BondedHertzMindlin law_of(const CaseDescription& d, double friction, const BondedHertzMindlin*) {
  return BondedHertzMindlin{BondedHertzMindlin::Params::from(d.material, friction, d.damping_beta(), d.bond_strength,
                                                             d.bonded_sliding_limit)};
}

/// Everything the stages of one run share.
struct Run {
  const CaseDescription& d;
  const RunOptions& options;
  RunProgress progress;
  StageCursor cursor;
  std::vector<SeriesRow> rows;
  StageHooks hooks;
  CellServo servo;
  Clock::time_point stage_started_at = Clock::now();

  Run(const CaseDescription& description, const RunOptions& run_options)
      : d(description), options(run_options), hooks(run_options.hooks) {
    const auto user_record = options.hooks.record;
    hooks.record = [this, user_record](const SeriesRow& row) {
      rows.push_back(row);
      if (user_record) user_record(row);
    };
  }

  [[nodiscard]] StageId stage() const { return static_cast<StageId>(progress.stage); }
  [[nodiscard]] StrainOrigin origin() const { return {progress.origin_axial_edge, progress.origin_volume}; }

  /// Saves the run to `path` (atomically).
  template <class Law, Rotation R>
  void save(const std::filesystem::path& path, const Simulation<Law, R>& sim) {
    progress.servo_integral = servo.integral();
    CheckpointWriter writer;
    writer.put_string("case", d.case_canonical_text());
    writer.put_string("preparation", d.preparation_canonical_text());
    writer.put_value("progress", progress);
    writer.put_value("cursor.steps", cursor.steps);
    writer.put("cursor.window", cursor.window);
    writer.put("cursor.coordination_window", cursor.coordination_window);
    writer.put_value("cursor.next_snapshot", cursor.next_snapshot);
    writer.put_value("cursor.warned_inertial", static_cast<std::uint8_t>(cursor.warned_inertial));
    writer.put("rows", rows);
    put_state(writer, "scene", sim.state());
    writer.commit(path);
  }

  template <class Law, Rotation R>
  void checkpoint(const Simulation<Law, R>& sim) {
    if (options.checkpoint_path.empty()) return;
    if (options.before_checkpoint) options.before_checkpoint();
    save(options.checkpoint_path, sim);
  }

  /// The stage hooks of `row`: the run's, with the row's record interval and the checkpoints.
  template <class Law, Rotation R>
  StageHooks hooks_of(const StagePlan& row, const Simulation<Law, R>& sim) {
    StageHooks stage_hooks = hooks;
    if (row.record_interval > 0) stage_hooks.record_interval = row.record_interval;
    if (!options.checkpoint_path.empty() && options.checkpoint_interval > 0) {
      stage_hooks.checkpoint_interval = options.checkpoint_interval;
      stage_hooks.checkpoint = [this, &sim](const StageCursor&) {
        add_time();
        checkpoint(sim);
      };
    }
    return stage_hooks;
  }

  /// Measures strains from here on and drives the axial rate from the first step (a stage with
  /// strain_origin_at_start, once: a resumed stage keeps its origin).
  template <class Law, Rotation R>
  void set_strain_origin(const StagePlan& row, Simulation<Law, R>& sim) {
    if (progress.origin_axial_edge != 0.0) return;
    progress.origin_axial_edge = sim.cell().edges().z;
    progress.origin_volume = sim.cell().volume();
    const Vec3 rates = sim.cell().true_strain_rates();
    sim.set_true_strain_rates({rates.x, rates.y, row.axes[2].target});
  }

  /// Runs `stop` at friction `friction` from the cursor to its end: the stage of `row`, or a part
  /// of it (an interval of its trim). The servo's integral carries over to the next part.
  template <class Law, Rotation R>
  void run_part(const StagePlan& row, const StopRule& stop, double friction, Simulation<Law, R>& sim) {
    sim.set_law(law_of(d, friction, static_cast<const Law*>(nullptr)));
    if (row.strain_origin_at_start) set_strain_origin(row, sim);
    servo = CellServo(row.axes, row.servo);
    servo.set_integral(progress.servo_integral);
    const StageHooks stage_hooks = hooks_of(row, sim);
    stage_started_at = Clock::now();
    if (row.strain_origin_at_start && cursor.steps == 0) {
      const SeriesRow start = make_row(sim, d.material, row.stage, origin());
      stage_detail::record_row(sim, hooks, start);
      cursor.peak_watch.add(start.axial_strain, start.deviator_stress);  // the rule sees every row
    }
    run_stage(sim, servo, d.material, row.stage, stop, origin(), stage_hooks, cursor);
    add_time();
    progress.servo_integral = servo.integral();
    cursor = StageCursor{};
  }

  /// The friction trim of `row` after its stop rule (docs/preparation.md#the-friction-trim), from
  /// where the run is in it. Throws StageFailure when the aim is out of reach.
  template <class Law, Rotation R>
  void run_trim(const StagePlan& row, Simulation<Law, R>& sim) {
    const TrimPlan& trim = row.trim;
    if (progress.trim_phase == 0) {
      run_part(row, row.stop, row.friction, sim);
      progress.trim_phase = 1;
      progress.trim_friction = row.friction;
    }
    if (progress.trim_phase == 1) {
      StopRule interval;
      interval.kind = StopRule::Kind::fixed_steps;
      interval.max_steps = trim.interval_steps;
      while (true) {
        if (cursor.steps == 0) {  // between intervals: decide (a resumed interval keeps its μ)
          const double e = observe(sim, d.material).void_ratio;
          if (e <= trim.void_ratio) break;
          const double next = next_trim_friction(progress.trim_friction, e, trim.void_ratio);
          if (progress.preparation.trim_steps >= trim.max_steps || next < kTrimFrictionFloor)
            throw StageFailure(fmt::format(
                "preparation: the target void ratio {:.4f} at the start of shear (aim e* = {:.4f} at {:g} kPa) is "
                "out of reach: the friction trim lowered μ from {:g} to {:.3g} in {} steps and e reached only {:.4f} "
                "(a nearly frictionless packing is the densest this preparation makes; {})",
                d.target_void_ratio, trim.void_ratio, d.bonding_pressure / 1e3, row.friction, progress.trim_friction,
                progress.preparation.trim_steps, e,
                next < kTrimFrictionFloor ? fmt::format("μ would fall below {:g}", kTrimFrictionFloor)
                                          : fmt::format("the trim's budget of {} steps is spent", trim.max_steps)));
          progress.trim_friction = next;
        }
        run_part(row, interval, progress.trim_friction, sim);
        progress.preparation.trim_steps += trim.interval_steps;
      }
      progress.trim_phase = 2;
    }
    run_part(row, row.stop, row.friction, sim);  // μ back to the generation friction, re-equilibrated
  }

  /// Runs the stage of `row` from the cursor to its end, and moves to the next one.
  template <class Law, Rotation R>
  void run_row(const StagePlan& row, Simulation<Law, R>& sim) {
    if (options.stage_started) options.stage_started(row.stage);
    if (row.trim.active) {
      run_trim(row, sim);
    } else {
      run_part(row, row.stop, row.friction, sim);
    }
    servo.reset_integral();
    progress.servo_integral = Vec3{};
    ++progress.stage;
  }

  /// The sample is prepared: what the preparation found; returns how it misses the case's targets
  /// ("" when it meets them).
  template <class Law, Rotation R>
  std::string finish_preparation(const StagePlan& row, const Simulation<Law, R>& sim) {
    const Observables o = observe(sim, d.material);
    PreparationResult& r = progress.preparation;
    r.generation_friction = row.friction;
    r.gas_velocity = d.gas_velocity;
    r.trim_friction = row.trim.active ? std::min(progress.trim_friction, row.friction) : row.friction;
    r.void_ratio = o.void_ratio;
    r.contacts = o.contacts;
    r.steps = sim.step_count();
    return target_miss(d, r);
  }

  void add_time() {
    const auto now = Clock::now();
    progress.stage_seconds[progress.stage - 1] += std::chrono::duration<double>(now - stage_started_at).count();
    stage_started_at = now;
  }
};

/// The scene and the run's progress saved in `reader` under key `expected_key`.
template <class History>
SimulationState<History> load(const CheckpointReader& reader, Run& run, std::string_view expected_key,
                              const std::filesystem::path& path) {
  const std::string key = reader.get_string(expected_key == run.d.case_canonical_text() ? "case" : "preparation");
  if (key != expected_key)
    throw std::runtime_error(
        fmt::format("{}: the file belongs to another case (its parameters differ)", path.string()));
  run.progress = reader.get_value<RunProgress>("progress");
  run.cursor.steps = reader.get_value<std::int64_t>("cursor.steps");
  run.cursor.window = reader.get<StageCursor::Sample>("cursor.window");
  if (reader.has("cursor.coordination_window"))
    run.cursor.coordination_window = reader.get<double>("cursor.coordination_window");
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

bool file_exists(const std::filesystem::path& path) { return !path.empty() && std::filesystem::exists(path); }

/// The plan's row of the stage the run is in (or starts); none once the plan is done.
std::optional<StagePlan> row_at(const Run& run) {
  for (const StagePlan& row : plan_stages(run.d))
    if (static_cast<int>(row.stage) == run.progress.stage) return row;
  return std::nullopt;
}

/// Whether the spheres rotate in the stage the run is in (or starts).
bool rotates_at(const Run& run) {
  const std::optional<StagePlan> row = row_at(run);
  return row && row->rotation;
}

/// `config` with the Δt of the stage the run is in (or starts): a scene continued in the shear
/// continues at the shear's Δt, which its saved clock counts in.
SimulationConfig config_at(const Run& run, SimulationConfig config) {
  if (const std::optional<StagePlan> row = row_at(run)) config.time_step = row->time_step;
  return config;
}

/// The scene at the Δt of `row` from its next step on (the shear's own, docs/model.md#time-step).
void match_time_step(Scene& scene, const StagePlan& row) {
  std::visit([&](auto& sim) { sim->set_time_step(row.time_step); }, scene);
}

/// The scene with the rotation policy of `row`: the same state continued by the other policy when
/// they differ (a locked scene drops the spins; a free one starts them from rest). A resumed run
/// builds its scene from the same state, so both take the same steps.
void match_rotation(Scene& scene, const StagePlan& row, const CaseDescription& d) {
  std::visit(
      [&](auto& sim) {
        using Sim = std::remove_reference_t<decltype(*sim)>;
        if (Sim::kRotates == row.rotation) return;
        using Law = std::remove_cvref_t<decltype(sim->law())>;
        SimulationConfig config = scene_config(d, sim->threads());
        config.time_step = sim->time_step();
        scene = make_scene<Law>(row.rotation, sim->state(), sim->law(), config);
      },
      scene);
}

/// The law the stage `run` is in (or starts) uses, for a scene built before its first row runs.
double friction_at(const Run& run) {
  return run.progress.stage >= static_cast<int>(StageId::bonding) ? run.d.shear_friction : run.d.generation_friction;
}

/// Stage 1: a new gas, the scene of the first row.
Scene new_gas(Run& run, const SimulationConfig& config) {
  if (run.options.stage_started) run.options.stage_started(StageId::generation);
  const auto start = Clock::now();
  const Packing gas = generate_gas(run.d);
  run.progress.stage_seconds[0] += std::chrono::duration<double>(Clock::now() - start).count();
  return make_scene<HertzMindlin>(rotates_at(run), gas, run.d.material,
                                  law_of(run.d, friction_at(run), static_cast<const HertzMindlin*>(nullptr)), config);
}

/// A given packing in place of stages 1–3 (docs/case-file.md, packing_file): the scene starts
/// where the preparation ends, with the packing's positions, radii, velocities and cell, and the
/// preparation's result measured on it; it is saved as the prepared sample when one is asked for.
Scene given_packing(Run& run, const SimulationConfig& config) {
  const CaseDescription& d = run.d;
  std::ifstream in(d.packing_file, std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (!in.good() && !in.eof()) throw std::runtime_error(fmt::format("packing_file {}: cannot read it", d.packing_file));
  if (sha256_hex(bytes) != d.packing_sha256)
    throw std::runtime_error(fmt::format(
        "packing_file {} changed since the case was read (its SHA-256 differs): read the case again", d.packing_file));
  const Packing packing = read_packing(d.packing_file);
  for (const StagePlan& row : plan_stages(d))
    if (row.ends_preparation) run.progress.stage = static_cast<int>(row.stage) + 1;
  Scene scene =
      make_scene<HertzMindlin>(rotates_at(run), packing, d.material,
                               law_of(d, friction_at(run), static_cast<const HertzMindlin*>(nullptr)), config);
  std::visit(
      [&](const auto& sim) {
        const Observables o = observe(*sim, d.material);
        PreparationResult& r = run.progress.preparation;
        r.generation_friction = d.generation_friction;
        r.gas_velocity = 0.0;
        r.trim_friction = d.generation_friction;
        r.void_ratio = o.void_ratio;
        r.contacts = o.contacts;
        r.steps = 0;
        if (!run.options.prepared_sample_path.empty() && !file_exists(run.options.prepared_sample_path))
          run.save(run.options.prepared_sample_path, *sim);
      },
      scene);
  return scene;
}

/// The scene the run continues: its checkpoint, else its prepared sample, else a new gas (stage 1).
Scene open_scene(Run& run, const SimulationConfig& config) {
  const CaseDescription& d = run.d;
  const RunOptions& options = run.options;
  if (file_exists(options.checkpoint_path)) {
    const CheckpointReader reader(options.checkpoint_path);
    // (The law is built after load(): its friction depends on the stage the checkpoint is in.)
    if (reader.get_value<RunProgress>("progress").bonded_scene) {
      auto state = load<BondedHertzMindlin::History>(reader, run, d.case_canonical_text(), options.checkpoint_path);
      return make_scene<BondedHertzMindlin>(
          rotates_at(run), state, law_of(d, d.shear_friction, static_cast<const BondedHertzMindlin*>(nullptr)),
          config_at(run, config));
    }
    auto state = load<HertzMindlin::History>(reader, run, d.case_canonical_text(), options.checkpoint_path);
    return make_scene<HertzMindlin>(rotates_at(run), state,
                                    law_of(d, friction_at(run), static_cast<const HertzMindlin*>(nullptr)),
                                    config_at(run, config));
  }
  if (file_exists(options.prepared_sample_path)) {
    const CheckpointReader reader(options.prepared_sample_path);
    auto state = load<HertzMindlin::History>(reader, run, d.preparation_canonical_text(), options.prepared_sample_path);
    return make_scene<HertzMindlin>(rotates_at(run), state,
                                    law_of(d, friction_at(run), static_cast<const HertzMindlin*>(nullptr)), config);
  }
  if (d.starts_from_packing()) return given_packing(run, config);
  return new_gas(run, config);
}

/// True while the scene runs the Hertz law (before a bonding event that bonded it).
bool is_hertz(const Scene& scene) {
  return std::visit(
      [](const auto& sim) { return std::is_same_v<std::remove_cvref_t<decltype(sim->law())>, HertzMindlin>; }, scene);
}

/// The bonding event (docs/model.md#protocol, bonding), once per run: with Γ > 0 every touching
/// pair of the Hertz scene is bonded and the scene runs the bonded law from then on.
void bonding_event(Run& run, Scene& scene) {
  if (run.progress.bonding_done) return;
  run.progress.bonding_done = 1;
  const CaseDescription& d = run.d;
  if (!(d.bond_strength > 0.0)) return;
  const auto start = Clock::now();
  const BondedHertzMindlin law = law_of(d, d.shear_friction, static_cast<const BondedHertzMindlin*>(nullptr));
  std::int64_t created = 0;
  const auto bond = [&](const HertzMindlin::History& h, double overlap, double effective_radius) {
    bool bonded_now = false;
    const auto out = BondedHertzMindlin::from_hertz(h, law, overlap, effective_radius, bonded_now);
    created += bonded_now ? 1 : 0;
    return out;
  };
  // The bonded scene keeps the Hertz scene's rotation policy.
  std::visit(
      [&](auto& hertz) {
        using Sim = std::remove_reference_t<decltype(*hertz)>;
        if constexpr (std::is_same_v<std::remove_cvref_t<decltype(hertz->law())>, HertzMindlin>) {
          constexpr Rotation kRotation = Sim::kRotates ? Rotation::free : Rotation::locked;
          auto bonded = std::make_unique<Simulation<BondedHertzMindlin, kRotation>>(*hertz, law, bond);
          run.progress.bonds_created = created;
          run.progress.bonded_scene = 1;
          run.progress.stage_seconds[static_cast<int>(StageId::bonding) - 1] +=
              std::chrono::duration<double>(Clock::now() - start).count();
          run.checkpoint(*bonded);
          scene = std::move(bonded);
        } else {
          throw std::logic_error("bonding event: the scene is bonded already");
        }
      },
      scene);
}

std::int64_t step_count(const Scene& scene) {
  return std::visit([](const auto& sim) { return sim->step_count(); }, scene);
}

/// The summary of a run that stopped once its sample was prepared.
CaseSummary preparation_summary(Run& run, const Scene& scene, std::vector<SeriesRow>* rows_out) {
  CaseSummary summary;
  summary.total_steps = step_count(scene);
  summary.preparation = run.progress.preparation;
  summary.stage_seconds.assign(run.progress.stage_seconds, run.progress.stage_seconds + 6);
  if (rows_out) *rows_out = run.rows;
  return summary;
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
  Scene scene = open_scene(run, config);
  if (step_count(scene) > 0 || run.progress.bonded_scene) {
    const std::int64_t step = step_count(scene);
    const auto rows_at_step =
        std::count_if(run.rows.begin(), run.rows.end(), [&](const SeriesRow& r) { return r.step == step; });
    if (options.resumed) options.resumed(step, static_cast<std::size_t>(rows_at_step));
  }
  // A preparation-only run stops at the first row after the prepared sample, while the scene is
  // not yet bonded.
  const auto stop_here = [&](bool prepared) { return prepared && options.stop_after_preparation && is_hertz(scene); };
  bool prepared = false;
  for (const StagePlan& row : plan_stages(d)) {
    const bool done = static_cast<int>(row.stage) < run.progress.stage;
    if (!done) {
      if (stop_here(prepared)) return preparation_summary(run, scene, rows_out);
      if (row.bonding_event_before) bonding_event(run, scene);
      match_rotation(scene, row, d);
      match_time_step(scene, row);
      std::visit([&](auto& sim) { run.run_row(row, *sim); }, scene);
      if (row.ends_preparation) {
        const std::string miss = std::visit([&](const auto& sim) { return run.finish_preparation(row, *sim); }, scene);
        if (!miss.empty()) throw StageFailure(fmt::format("preparation: {}", miss));
      }
      if (row.ends_preparation && !options.prepared_sample_path.empty() && !file_exists(options.prepared_sample_path))
        std::visit([&](const auto& sim) { run.save(options.prepared_sample_path, *sim); }, scene);
      std::visit([&](const auto& sim) { run.checkpoint(*sim); }, scene);
    }
    prepared = prepared || row.ends_preparation;
  }
  if (stop_here(prepared)) return preparation_summary(run, scene, rows_out);
  CaseSummary summary = summarize_shear(run.rows, d.fidelity.final_axial_strain);
  summary.total_steps = step_count(scene);
  summary.bonds_created = run.progress.bonds_created;
  summary.preparation = run.progress.preparation;
  summary.bonds_broken = std::visit([](const auto& sim) { return sim->broken_bond_count(); }, scene);
  summary.stage_seconds.assign(run.progress.stage_seconds, run.progress.stage_seconds + 6);
  if (rows_out) *rows_out = std::move(run.rows);
  return summary;
}

}  // namespace triax
