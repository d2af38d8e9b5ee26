#pragma once
// Small cases at the extremes of the model's range (docs/stability.md), run through the protocol
// (engine/protocol/triaxial_run.h), and the scene they end in, read back from the run's
// checkpoint so that a test can go on with the engine directly.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/checkpoint_file.h"
#include "engine/io/checkpoint_state.h"
#include "engine/protocol/servo.h"
#include "engine/protocol/triaxial_run.h"

namespace triax::test {

/// A fast case: 300 spheres, short preparation stages, a fast shear; Γ, σc and the final strain
/// as given. c = 0.3 (the draft preset's).
inline CaseDescription extreme_case(double bond_strength, double confining_pressure, double final_axial_strain,
                                    DensityClass density = DensityClass::medium_dense) {
  CaseDescription d;
  d.name = "extreme";
  d.density = density;
  d.generation_friction = density == DensityClass::loose ? 0.3 : 0.1;
  d.bond_strength = bond_strength;
  d.confining_pressure = confining_pressure;
  d.seed = 3;
  d.fidelity.preset = "test";
  d.fidelity.particle_count = 300;
  d.fidelity.time_step_factor = 0.3;
  d.fidelity.shear_strain_rate = 2e-3;
  d.fidelity.final_axial_strain = final_axial_strain;
  d.fidelity.first_compression_min_steps = 1000;
  d.fidelity.first_compression_max_steps = 40000;
  d.fidelity.equilibration_steps = 1000;
  return d;
}

inline std::filesystem::path scratch_path(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("triax-stability-test-" + std::to_string(::getpid()) + "-" + name + ".checkpoint");
}

/// The case run end to end; `rows` gets its time series (every `record_interval` steps).
struct FinishedCase {
  CaseSummary summary;
  std::vector<SeriesRow> rows;
  std::filesystem::path checkpoint;  ///< the scene at the end (removed by the destructor)

  FinishedCase() = default;
  FinishedCase(const FinishedCase&) = delete;
  FinishedCase& operator=(const FinishedCase&) = delete;
  ~FinishedCase() {
    std::error_code ignored;
    if (!checkpoint.empty()) std::filesystem::remove(checkpoint, ignored);
  }

  /// The scene at the end of the shear, in the law the run ended with.
  template <class History>
  [[nodiscard]] SimulationState<History> final_state() const {
    return get_state<History>(CheckpointReader(checkpoint), "scene");
  }
};

inline void run_case(const CaseDescription& d, const std::string& name, FinishedCase& out,
                     std::int64_t record_interval = 200) {
  out.checkpoint = scratch_path(name);
  std::filesystem::remove(out.checkpoint);
  RunOptions options;
  options.checkpoint_path = out.checkpoint;
  options.hooks.record_interval = record_interval;
  out.summary = run_triaxial_test(d, options, &out.rows);
}

/// Rows of the shear (stage 6).
inline std::vector<SeriesRow> shear_rows(const std::vector<SeriesRow>& rows) {
  std::vector<SeriesRow> out;
  for (const SeriesRow& r : rows)
    if (r.stage == static_cast<int>(StageId::shear)) out.push_back(r);
  return out;
}

/// The protocol's shear servo for `d` at time step `dt` (engine/protocol/stage_plan.cpp:
/// integral time 200 steps, rate cap from the preparation inertial number, ≥ 10× the shear rate).
inline CellServo shear_servo(const CaseDescription& d, double dt) {
  ServoSettings settings;
  settings.max_strain_rate =
      std::max(strain_rate_for_inertial_number(d.fidelity.preparation_inertial_number, d.confining_pressure,
                                               d.material.density, d.psd.mean_diameter()),
               10.0 * d.fidelity.shear_strain_rate);
  settings.integral_time = 200.0 * dt;
  return CellServo({AxisControl::stress(d.confining_pressure), AxisControl::stress(d.confining_pressure),
                    AxisControl::strain_rate(d.fidelity.shear_strain_rate)},
                   settings);
}

/// Rayleigh time of the smallest sphere of `d`'s PSD, s (docs/model.md#time-step), written out here.
inline double rayleigh_time_of(const CaseDescription& d) {
  const double radius = 0.5 * d.psd.min_diameter();
  const double shear_modulus = d.material.young_modulus / (2.0 * (1.0 + d.material.poisson_ratio));
  return std::numbers::pi * radius * std::sqrt(d.material.density / shear_modulus) /
         (0.1631 * d.material.poisson_ratio + 0.8766);
}

}  // namespace triax::test
