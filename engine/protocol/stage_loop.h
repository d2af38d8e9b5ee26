#pragma once
// The loop every loading stage shares: step the scene, let the servo set the cell's strain
// rates from the stress of that step, record the time series, report progress, and stop when
// the stage's condition holds (a steady state at the target, or a strain reached).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "engine/dynamics/simulation.h"
#include "engine/observables/observables.h"
#include "engine/protocol/peak_confirmation.h"
#include "engine/protocol/servo.h"

namespace triax {

enum class StageId : int {
  generation = 1,
  first_compression = 2,
  compression_to_bonding = 3,
  bonding = 4,
  compression_to_confinement = 5,
  shear = 6,
};
const char* stage_name(StageId stage);

/// One row of the time series of a case (docs/model.md#protocol, shear).
struct SeriesRow {
  std::int64_t step = 0;
  double time = 0.0;                                   ///< s
  int stage = 0;                                       ///< StageId
  double axial_strain = 0.0;                           ///< εa = −ln(Lz/Lz0) from the start of shear
  double volumetric_strain = 0.0;                      ///< εv = −ln(V/V0) from the start of shear
  double sigma_x = 0.0, sigma_y = 0.0, sigma_z = 0.0;  ///< Pa
  double mean_stress = 0.0;                            ///< p, Pa
  double deviator_stress = 0.0;                        ///< q, Pa
  double void_ratio = 0.0;
  std::int64_t bonds_intact = 0;
  std::int64_t bonded_contacts = 0;  ///< touching pairs with an intact bond
  std::int64_t contacts = 0;
  double coordination = 0.0;             ///< Z
  double mechanical_coordination = 0.0;  ///< Zm
  double inertial_number = 0.0;
  double kinetic_energy = 0.0;  ///< J
  double unbalanced_force_ratio = 0.0;
};

/// What the loop reports to the user while it runs.
struct Progress {
  StageId stage;
  std::int64_t stage_steps;   ///< steps done in this stage
  double axial_strain;        ///< during shear
  double final_axial_strain;  ///< during shear
  const SeriesRow* last_row;  ///< latest record (may be null)
};

/// When a stage is done.
struct StopRule {
  /// fixed_steps: exactly max_steps steps holding the servo's targets (a step of the friction trim).
  enum class Kind { steady_at_pressure, axial_strain, fixed_steps } kind = Kind::steady_at_pressure;
  double target_pressure = 0.0;                  ///< Pa, for steady_at_pressure
  double minimum_mechanical_coordination = 0.0;  ///< Zm the steady state must exceed...
  /// ...unless Zm has stopped changing: (max − min)/mean of Zm over this many steps at most
  /// coordination_tolerance (0 = Zm must exceed the minimum), docs/preparation.md#stage-2.
  std::int64_t coordination_window_steps = 0;
  double coordination_tolerance = 0.01;  ///< relative
  std::int64_t window_steps = 5000;      ///< steadiness window
  std::int64_t min_steps = 0;
  std::int64_t max_steps = 1000000;  ///< failure when reached without the condition
  double final_axial_strain = 0.0;   ///< for axial_strain
  /// axial_strain only: end as soon as the recorded rows confirm the peak (docs/early-stop.md),
  /// at the latest at final_axial_strain.
  bool stop_after_peak = false;
  PeakConfirmation peak_confirmation = kPeakConfirmation;
  double pressure_tolerance = 0.01;    ///< relative, every axis
  double void_ratio_tolerance = 2e-4;  ///< absolute change of e over the window
  double contact_tolerance = 0.01;     ///< relative change of the contact count over the window
  /// At max_steps, accept a state that holds the pressure but is not yet steady (with a warning)
  /// instead of failing; the stage fails only when the pressure is not held.
  bool accept_at_budget = true;
};

/// Thrown when a stage cannot reach its condition within its budget, or the physics fails.
class StageFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Thrown when a run stops because StageHooks::stop_requested said so, after its checkpoint (when
/// checkpoints are on) has saved the state of that very step: not a failure, the run continues
/// from there.
class RunStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reference lengths of the shear (εa, εv are measured from them).
struct StrainOrigin {
  double axial_edge = 0.0;  ///< Lz0, m
  double volume = 0.0;      ///< V0, m³
};

template <class Law, Rotation R>
SeriesRow make_row(const Simulation<Law, R>& sim, const Material& material, StageId stage, const StrainOrigin& origin) {
  const Observables o = observe(sim, material);
  SeriesRow row;
  row.step = sim.step_count();
  row.time = sim.time();
  row.stage = static_cast<int>(stage);
  if (origin.axial_edge > 0.0) {
    row.axial_strain = -std::log(sim.cell().edges().z / origin.axial_edge);
    row.volumetric_strain = -std::log(sim.cell().volume() / origin.volume);
  }
  row.sigma_x = o.stress(0, 0);
  row.sigma_y = o.stress(1, 1);
  row.sigma_z = o.stress(2, 2);
  row.mean_stress = o.mean_stress;
  row.deviator_stress = o.deviator_stress;
  row.void_ratio = o.void_ratio;
  row.bonds_intact = o.bonds_intact;
  row.bonded_contacts = o.bonded_contacts;
  row.contacts = o.contacts;
  row.coordination = o.coordination;
  row.mechanical_coordination = o.mechanical_coordination;
  row.inertial_number = o.inertial_number;
  row.kinetic_energy = o.kinetic_energy;
  row.unbalanced_force_ratio = o.unbalanced_force_ratio;
  return row;
}

/// Where a stage is: steps done and the steadiness window. Plain data, saved in checkpoints, so
/// a resumed stage takes exactly the decisions the uninterrupted one would.
struct StageCursor {
  struct Sample {
    double void_ratio;
    std::int64_t contacts;
  };
  std::int64_t steps = 0;
  std::vector<Sample> window;
  std::vector<double> coordination_window;  ///< Zm at the checks of the last coordination_window_steps
  std::uint64_t next_snapshot = 0;
  bool warned_inertial = false;  ///< the quasi-static warning was given in this stage
  /// axial_strain stages: the peak rule over the rows recorded so far. Not saved: a resumed run
  /// rebuilds it from the rows of its checkpoint.
  PeakWatch peak_watch;
};

/// Inertial number above which a shear is not quasi-static (docs/model.md#periodic-cell-and-stress).
inline constexpr double kQuasiStaticInertialNumber = 1e-3;

struct StageHooks {
  std::function<void(const SeriesRow&)> record;  ///< each recorded row
  /// The cell's edges Lx, Ly, Lz (m) at each recorded row, just before `record` gets the row.
  std::function<void(const Vec3&)> record_cell;
  std::function<void(const Progress&)> progress;       ///< after each record
  std::function<void(const StageCursor&)> checkpoint;  ///< asked every checkpoint_interval steps
  /// Polled at every record, after the step's record: true = checkpoint now, then throw RunStopped
  /// (e.g. on SIGTERM at a cluster job's time limit).
  std::function<bool()> stop_requested;
  std::function<void(const BondBreak&)> bond_break;  ///< each bond that breaks, with its axial strain
  std::function<void(const std::string&)> warning;   ///< something the user should know
  /// Polled at every record: the threads the scene may use now (e.g. more at a sweep's tail).
  std::function<int()> thread_budget;
  /// Particle snapshots during an axial-strain stage, at these strains (ascending).
  std::vector<double> snapshot_strains;
  /// The particles, their bonds and contacts (observe_network) at each of those strains.
  std::function<void(const Packing&, const ContactNetwork&, std::int64_t step, double time)> snapshot;
  std::int64_t record_interval = 1000;
  std::int64_t checkpoint_interval = 0;  ///< 0 = never
};

namespace stage_detail {

/// Hands a recorded row to the hooks: the cell's edges, then the row.
template <class Law, Rotation R>
void record_row(const Simulation<Law, R>& sim, const StageHooks& hooks, const SeriesRow& row) {
  if (hooks.record_cell) hooks.record_cell(sim.cell().edges());
  if (hooks.record) hooks.record(row);
}

/// One step of the scene and of the servo (which sets the cell's strain rates from the step's
/// stress), and the bonds that broke in it, handed to the hooks with the axial strain.
template <class Law, Rotation R>
void step_with_servo(Simulation<Law, R>& sim, CellServo& servo, const StrainOrigin& origin, const StageHooks& hooks) {
  sim.step();
  sim.set_true_strain_rates(servo.update(sim.contact_stress(), sim.affine_stiffness(), sim.time_step()));
  if constexpr (Simulation<Law, R>::kCanBreak) {
    if (hooks.bond_break) {
      const double strain = origin.axial_edge > 0.0 ? -std::log(sim.cell().edges().z / origin.axial_edge) : 0.0;
      for (BondBreak b : sim.take_breaks()) {
        b.axial_strain = strain;
        hooks.bond_break(b);
      }
    } else {
      sim.take_breaks();
    }
  }
}

/// The row of the current state; a non-finite stress is a failure.
template <class Law, Rotation R>
SeriesRow checked_row(const Simulation<Law, R>& sim, const Material& material, StageId stage,
                      const StrainOrigin& origin) {
  SeriesRow row = make_row(sim, material, stage, origin);
  if (!std::isfinite(row.mean_stress)) throw StageFailure(fmt::format("non-finite stress at step {}", row.step));
  return row;
}

/// What the steadiness test of a steady_at_pressure stage found at one check.
struct Steadiness {
  bool at_pressure = false;      ///< every axis within the pressure tolerance of the target
  bool steady_volume = false;    ///< e varied less than the tolerance over the window
  bool steady_contacts = false;  ///< the contact count varied less than the tolerance over the window
  bool coordinated = false;      ///< Zm above the rule's minimum, or no longer changing
  [[nodiscard]] bool steady() const { return at_pressure && steady_volume && steady_contacts && coordinated; }
};

/// Adds `row` to the steadiness window (the last `window_samples` checks) and tests the state.
inline Steadiness check_steadiness(const SeriesRow& row, const StopRule& rule, StageCursor& cursor,
                                   std::size_t window_samples, std::size_t coordination_samples) {
  std::vector<StageCursor::Sample>& window = cursor.window;
  window.push_back({row.void_ratio, row.contacts});
  if (window.size() > window_samples) window.erase(window.begin());
  bool stationary_coordination = false;
  if (coordination_samples > 0) {
    std::vector<double>& zm = cursor.coordination_window;
    zm.push_back(row.mechanical_coordination);
    if (zm.size() > coordination_samples) zm.erase(zm.begin());
    if (zm.size() == coordination_samples) {
      const auto [low, high] = std::minmax_element(zm.begin(), zm.end());
      double mean = 0.0;
      for (const double z : zm) mean += z;
      mean /= static_cast<double>(zm.size());
      stationary_coordination = mean > 0.0 && *high - *low <= rule.coordination_tolerance * mean;
    }
  }
  Steadiness out;
  const double target = rule.target_pressure;
  out.at_pressure = std::abs(row.sigma_x - target) <= rule.pressure_tolerance * target &&
                    std::abs(row.sigma_y - target) <= rule.pressure_tolerance * target &&
                    std::abs(row.sigma_z - target) <= rule.pressure_tolerance * target;
  if (window.size() == window_samples) {
    double e_min = window.front().void_ratio, e_max = e_min;
    std::int64_t c_min = window.front().contacts, c_max = c_min;
    for (const StageCursor::Sample& sample : window) {
      e_min = std::min(e_min, sample.void_ratio);
      e_max = std::max(e_max, sample.void_ratio);
      c_min = std::min(c_min, sample.contacts);
      c_max = std::max(c_max, sample.contacts);
    }
    out.steady_volume = e_max - e_min <= rule.void_ratio_tolerance;
    out.steady_contacts = static_cast<double>(c_max - c_min) <= rule.contact_tolerance * static_cast<double>(c_max);
  }
  out.coordinated = row.mechanical_coordination > rule.minimum_mechanical_coordination || stationary_coordination;
  return out;
}

/// The warning of a stage that spent its budget holding the pressure before it was steady.
inline std::string budget_warning(StageId stage, const StopRule& rule, const Steadiness& found, const SeriesRow& row) {
  return fmt::format("{}: budget of {} steps reached at {:.6g} Pa before a steady state ({}{}{})", stage_name(stage),
                     rule.max_steps, rule.target_pressure, found.steady_volume ? "" : "void ratio still changing; ",
                     found.steady_contacts ? "" : "contact count still changing; ",
                     found.coordinated
                         ? ""
                         : fmt::format("Zm = {:.3f} not above {:.3g} and still changing", row.mechanical_coordination,
                                       rule.minimum_mechanical_coordination));
}

/// After a step of an axial_strain stage: snapshots, the row (when due), and whether the stage
/// is done (the final strain reached, or the peak confirmed when the rule stops after it).
template <class Law, Rotation R>
bool strain_stage_done(Simulation<Law, R>& sim, const Material& material, StageId stage, const StopRule& rule,
                       const StrainOrigin& origin, const StageHooks& hooks, StageCursor& cursor, bool record_now) {
  const double strain = -std::log(sim.cell().edges().z / origin.axial_edge);
  const bool done = strain >= rule.final_axial_strain;
  while (hooks.snapshot && cursor.next_snapshot < hooks.snapshot_strains.size() &&
         strain >= hooks.snapshot_strains[cursor.next_snapshot]) {
    hooks.snapshot(sim.packing(), observe_network(sim), sim.step_count(), sim.time());
    ++cursor.next_snapshot;
  }
  if (record_now || done) {
    const SeriesRow row = checked_row(sim, material, stage, origin);
    // docs/model.md#periodic-cell-and-stress: quasi-static while I ≲ 1e-3; say so once per stage when the shear leaves
    // it.
    if (row.inertial_number > kQuasiStaticInertialNumber && !cursor.warned_inertial && hooks.warning) {
      cursor.warned_inertial = true;
      hooks.warning(
          fmt::format("{}: inertial number {:.2g} at εa = {:.3f} is above {:g}: the shear is no "
                      "longer quasi-static (lower the strain rate)",
                      stage_name(stage), row.inertial_number, strain, kQuasiStaticInertialNumber));
    }
    record_row(sim, hooks, row);
    if (hooks.progress) hooks.progress({stage, cursor.steps, strain, rule.final_axial_strain, &row});
    const bool peak_confirmed = cursor.peak_watch.add(row.axial_strain, row.deviator_stress, rule.peak_confirmation);
    if (peak_confirmed && rule.stop_after_peak) return true;
  }
  return done;
}

/// After a step of a steady_at_pressure stage: the row (when due), the steadiness check every
/// tenth of the window, and whether the stage is done (steady, or its budget spent at pressure).
/// Throws StageFailure when the budget and a window more are spent without holding the pressure.
template <class Law, Rotation R>
bool pressure_stage_done(Simulation<Law, R>& sim, const Material& material, StageId stage, const StopRule& rule,
                         const StrainOrigin& origin, const StageHooks& hooks, StageCursor& cursor, bool record_now) {
  const std::int64_t steps = cursor.steps;
  const std::int64_t check_interval = std::max<std::int64_t>(1, rule.window_steps / 10);
  const std::size_t window_samples = static_cast<std::size_t>(rule.window_steps / check_interval) + 1;
  const std::size_t coordination_samples =
      rule.coordination_window_steps > 0 ? static_cast<std::size_t>(rule.coordination_window_steps / check_interval) + 1
                                         : 0;
  if (steps % check_interval == 0 || record_now) {
    const SeriesRow row = checked_row(sim, material, stage, origin);
    if (record_now) {
      record_row(sim, hooks, row);
      if (hooks.progress) hooks.progress({stage, steps, 0.0, 0.0, &row});
    }
    if (steps % check_interval == 0) {
      const Steadiness found = check_steadiness(row, rule, cursor, window_samples, coordination_samples);
      if (found.steady() && steps >= rule.min_steps) {
        if (!record_now) record_row(sim, hooks, row);
        return true;
      }
      if (steps >= rule.max_steps && found.at_pressure && rule.accept_at_budget) {
        // The budget is spent with the stress held: go on, and say what was not yet steady.
        if (hooks.warning) hooks.warning(budget_warning(stage, rule, found, row));
        if (!record_now) record_row(sim, hooks, row);
        return true;
      }
    }
  }
  if (steps >= rule.max_steps + rule.window_steps)
    throw StageFailure(fmt::format("{}: servo did not reach a steady state at {:.6g} Pa within {} steps",
                                   stage_name(stage), rule.target_pressure, rule.max_steps));
  return false;
}

/// After a step of a fixed_steps stage: the row (when due), and whether max_steps are done.
template <class Law, Rotation R>
bool fixed_steps_done(Simulation<Law, R>& sim, const Material& material, StageId stage, const StopRule& rule,
                      const StrainOrigin& origin, const StageHooks& hooks, StageCursor& cursor, bool record_now) {
  if (record_now) {
    const SeriesRow row = checked_row(sim, material, stage, origin);
    record_row(sim, hooks, row);
    if (hooks.progress) hooks.progress({stage, cursor.steps, 0.0, 0.0, &row});
  }
  return cursor.steps >= rule.max_steps;
}

/// The checkpoint every checkpoint_interval steps, and a stop on request (at a record): the
/// checkpoint of this very step, then RunStopped.
template <class Law, Rotation R>
void checkpoint_or_stop(const Simulation<Law, R>& sim, StageId stage, const StageHooks& hooks, StageCursor& cursor,
                        bool record_now) {
  const bool checkpoint_now =
      hooks.checkpoint && hooks.checkpoint_interval > 0 && cursor.steps % hooks.checkpoint_interval == 0;
  if (checkpoint_now) hooks.checkpoint(cursor);
  if (record_now && hooks.stop_requested && hooks.stop_requested()) {
    if (hooks.checkpoint && !checkpoint_now) hooks.checkpoint(cursor);
    throw RunStopped(fmt::format("stopped on request at step {} ({}){}", sim.step_count(), stage_name(stage),
                                 hooks.checkpoint ? ", checkpointed there" : ", without a checkpoint"));
  }
}

}  // namespace stage_detail

/// Runs one stage from `cursor` (fresh, or restored from a checkpoint) until its stop rule holds.
/// Returns the steps the stage took.
template <class Law, Rotation R>
std::int64_t run_stage(Simulation<Law, R>& sim, CellServo& servo, const Material& material, StageId stage,
                       const StopRule& rule, const StrainOrigin& origin, const StageHooks& hooks, StageCursor& cursor) {
  using namespace stage_detail;
  while (true) {
    step_with_servo(sim, servo, origin, hooks);
    ++cursor.steps;
    const bool record_now = hooks.record_interval > 0 && cursor.steps % hooks.record_interval == 0;
    if (record_now && hooks.thread_budget) sim.set_threads(hooks.thread_budget());
    bool done = false;
    if (rule.kind == StopRule::Kind::axial_strain) {
      done = strain_stage_done(sim, material, stage, rule, origin, hooks, cursor, record_now);
    } else if (rule.kind == StopRule::Kind::fixed_steps) {
      done = fixed_steps_done(sim, material, stage, rule, origin, hooks, cursor, record_now);
    } else {
      done = pressure_stage_done(sim, material, stage, rule, origin, hooks, cursor, record_now);
    }
    if (done) return cursor.steps;
    checkpoint_or_stop(sim, stage, hooks, cursor, record_now);
  }
}

}  // namespace triax
