#pragma once
// The protocol as data (docs/model.md#protocol): one row per loaded stage — its servo targets and
// settings, its stop rule, its friction, and what it records and saves — built from a case
// description and run, row after row, by one loop (triaxial_run.cpp). Adding a stage is adding a
// row to plan_stages(). Stage 1 (generation) makes the gas the first row starts from.
#include <array>
#include <cstdint>
#include <vector>

#include "engine/protocol/case_description.h"
#include "engine/protocol/preparation_target.h"
#include "engine/protocol/servo.h"
#include "engine/protocol/stage_loop.h"

namespace triax {

struct StagePlan {
  StageId stage = StageId::first_compression;
  double friction = 0.0;   ///< Coulomb μ of the contact law during the stage, dimensionless
  double time_step = 0.0;  ///< Δt of the stage, s
  /// The spheres rotate during the stage: it runs a scene of Rotation::free (docs/model.md#rotation).
  bool rotation = false;
  std::array<AxisControl, 3> axes{};  ///< the servo's target per axis: a stress (Pa) or a true strain rate (1/s)
  ServoSettings servo;                ///< the servo's strain-rate cap (1/s) and integral time (s)
  StopRule stop;                      ///< when the stage is done
  /// Steps between recorded rows; 0: the run's default (StageHooks::record_interval).
  std::int64_t record_interval = 0;
  /// The bonding event (docs/model.md#protocol, bonding) comes first: the touching pairs are bonded
  /// and the scene runs the bonded law from then on (when Γ > 0).
  bool bonding_event_before = false;
  /// Strains are measured from the stage's start (the shear's origin Lz0, V0), the axial rate is
  /// driven from its first step, and a row is recorded at its start.
  bool strain_origin_at_start = false;
  /// At its end the sample is prepared: it is saved as the prepared sample (when the run keeps
  /// one), and a run asked to stop after preparation stops.
  bool ends_preparation = false;
  /// After its stop rule holds, the friction trim to the void-ratio target (docs/preparation.md).
  TrimPlan trim;
};

/// The stages of `description`, 2 to 6, in the order they run.
std::vector<StagePlan> plan_stages(const CaseDescription& description);

/// The servo settings of a preparation stage at mean stress `pressure` (Pa): the strain-rate cap of
/// the case's preparation inertial number, and the integral time (docs/servo.md).
ServoSettings preparation_servo(const CaseDescription& description, double pressure);

}  // namespace triax
