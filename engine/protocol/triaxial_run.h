#pragma once
// One triaxial test end to end (docs/model.md#protocol): generation, isotropic compression to 10 kPa and to
// 80 kPa, friction reset and bonding at 80 kPa, compression to σc, shear at a constant axial
// true strain rate with the lateral stresses held at σc. Resumable: with a checkpoint path the
// complete state is saved at every stage end and every `checkpoint_interval` steps, and a run
// started on an existing checkpoint continues it with identical bits. The stages are the rows of
// plan_stages() (engine/protocol/stage_plan.h), run one after the other by one loop.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "engine/protocol/case_description.h"
#include "engine/protocol/preparation_target.h"
#include "engine/protocol/stage_loop.h"

namespace triax {

/// The headline numbers of one test (docs/model.md#analysis).
struct CaseSummary {
  double void_ratio_start_of_shear = 0.0;
  std::int64_t bonds_created = 0;
  double peak_deviator_stress = 0.0;  ///< q at the peak, Pa
  double peak_axial_strain = 0.0;     ///< εa at the peak
  double peak_mean_stress = 0.0;      ///< p' at the peak, Pa
  /// The critical state, over the last 10% of final_axial_strain; NaN when the shear stopped
  /// before final_axial_strain (fidelity.shear_stop = after_peak, docs/early-stop.md).
  double critical_mean_stress = 0.0;      ///< p' averaged over the last 10% of strain, Pa
  double critical_deviator_stress = 0.0;  ///< q, same window, Pa
  double critical_void_ratio = 0.0;       ///< e, same window
  double critical_q_slope = 0.0;          ///< dq/dεa over the window, Pa
  double critical_e_slope = 0.0;          ///< de/dεa over the window
  std::int64_t bonds_broken = 0;
  std::int64_t shear_steps = 0;       ///< time steps of the shear (stage 6)
  double shear_end_strain = 0.0;      ///< εa of the shear's last row: final_axial_strain, or where it stopped
  bool reached_final_strain = false;  ///< the shear ran to final_axial_strain
  std::int64_t total_steps = 0;
  std::vector<double> stage_seconds;  ///< wall time per stage (index = StageId − 1)
  PreparationResult preparation;      ///< the knob values and the state of the prepared sample
};

struct RunOptions {
  int threads = 1;
  StageHooks hooks;
  std::function<void(StageId)> stage_started;
  /// Called once before running when the run continues a checkpoint or a prepared sample, with
  /// the step S it continues from and how many rows it had recorded at step S itself: outputs
  /// written past S, or past that many rows of step S, are stale. (A checkpoint at a stage's end
  /// comes before the next stage's first row, of the same step, which the run records again.)
  std::function<void(std::int64_t step, std::size_t rows_at_step)> resumed;
  /// Called just before each checkpoint is committed: the outputs must then hold every row
  /// recorded so far (a checkpoint ahead of its outputs would lose the rows between, were the
  /// process killed before they reached the disk).
  std::function<void()> before_checkpoint;
  std::filesystem::path checkpoint_path;  ///< empty: no checkpoints
  std::int64_t checkpoint_interval = 0;   ///< steps between checkpoints (0: stage ends only)
  /// The prepared sample (state at the bonding moment, docs/model.md#protocol, bonding, before bonds): read
  /// when it exists, written when it does not. Empty: not used.
  std::filesystem::path prepared_sample_path;
  bool stop_after_preparation = false;  ///< end once the prepared sample exists
};

/// Computes the summary of a recorded shear (rows of stage 6 only are used): the peak is the row
/// of max q (the first on a tie); the critical state is NaN unless the last row reached
/// `final_axial_strain`.
CaseSummary summarize_shear(const std::vector<SeriesRow>& rows, double final_axial_strain);

/// Runs the case from the gas (or from its checkpoint / prepared sample) to the end of the
/// shear. Throws StageFailure on a physics failure. `rows` receives every recorded row.
CaseSummary run_triaxial_test(const CaseDescription& description, const RunOptions& options,
                              std::vector<SeriesRow>* rows = nullptr);

}  // namespace triax
