// End-to-end runs of small triaxial tests: resume from a checkpoint gives the same bits as an
// uninterrupted run; the physical trends a user checks first.
#include "engine/protocol/triaxial_run.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "engine/protocol/peak_confirmation.h"
#include "tests/engine/protocol/cut_and_resume.h"

namespace triax {
namespace {

/// A fast case: few spheres, short stages, a fast shear to 8% strain.
CaseDescription small_case(double bond_strength, DensityClass density = DensityClass::loose) {
  CaseDescription d;
  d.name = "small";
  d.density = density;
  d.generation_friction = density == DensityClass::loose ? 0.3 : 0.1;
  d.bond_strength = bond_strength;
  d.confining_pressure = 100e3;
  d.seed = 11;
  d.fidelity.preset = "test";
  d.fidelity.particle_count = 300;
  d.fidelity.time_step_factor = 0.3;
  d.fidelity.shear_time_step_factor = 0.0;  // the shear at the same c
  d.fidelity.shear_strain_rate = 2e-3;
  d.fidelity.final_axial_strain = 0.08;
  d.fidelity.first_compression_min_steps = 1000;
  d.fidelity.first_compression_max_steps = 40000;
  d.fidelity.preparation_inertial_number = 1e-2;
  d.fidelity.equilibration_steps = 1000;
  return d;
}

using test_support::scratch;

void expect_same_rows(const std::vector<SeriesRow>& a, const std::vector<SeriesRow>& b) {
  for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k)
    if (std::memcmp(&a[k], &b[k], sizeof(SeriesRow)) != 0) {
      ADD_FAILURE() << "first difference at row " << k << ", steps " << a[k].step << " vs " << b[k].step << ", stage "
                    << a[k].stage << " vs " << b[k].stage << ", p " << a[k].mean_stress << " vs " << b[k].mean_stress;
      break;
    }
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k)
    EXPECT_EQ(std::memcmp(&a[k], &b[k], sizeof(SeriesRow)), 0) << "row " << k << " at step " << a[k].step;
}

/// Where to cut the run: in the middle of these stages of the uninterrupted run (so the test does
/// not depend on how many steps a build's rounding makes the stages take).
class Resume : public ::testing::TestWithParam<std::pair<int, int>> {};

std::int64_t middle_of_stages(const std::vector<SeriesRow>& rows, int first_stage, int last_stage) {
  std::int64_t begin = -1, end = -1;
  for (const SeriesRow& r : rows) {
    if (r.stage < first_stage || r.stage > last_stage) continue;
    if (begin < 0) begin = r.step;
    end = r.step;
  }
  return (begin + end) / 2;
}

TEST_P(Resume, CutAndResumedRunEqualsTheUninterruptedOneBitForBit) {
  const CaseDescription d = small_case(20.0);
  RunOptions plain;
  plain.hooks.record_interval = 250;
  std::vector<SeriesRow> reference;
  const CaseSummary expected = run_triaxial_test(d, plain, &reference);

  const std::int64_t stop_at = middle_of_stages(reference, GetParam().first, GetParam().second);
  ASSERT_GT(stop_at, 0);
  const test_support::Resumed resumed = test_support::cut_and_resume(
      d, plain, scratch("resume.ckp"), 3000, [&](const SeriesRow& row) { return row.step >= stop_at; });
  const CaseSummary& got = resumed.summary;
  EXPECT_GT(resumed.resumed_from, 0);
  EXPECT_LE(resumed.resumed_from, stop_at);
  expect_same_rows(reference, resumed.rows);
  EXPECT_EQ(got.total_steps, expected.total_steps);
  EXPECT_EQ(got.bonds_created, expected.bonds_created);
  EXPECT_EQ(got.bonds_broken, expected.bonds_broken);
  EXPECT_EQ(std::memcmp(&got.peak_deviator_stress, &expected.peak_deviator_stress, sizeof(double)), 0);
}

// A checkpoint is a promise that the outputs hold every row before it: the run asks its outputs to
// write them out (before_checkpoint) after the last row recorded and before each checkpoint it
// commits (seen as a new file: a checkpoint is committed by renaming a new file over the old).
TEST(Checkpoints, EachIsCommittedAfterTheOutputsWereAskedToWriteEveryRowBeforeIt) {
  const CaseDescription d = small_case(20.0);
  const std::filesystem::path checkpoint = scratch("flush-order.ckp");
  std::filesystem::remove(checkpoint);
  RunOptions options;
  options.hooks.record_interval = 250;
  options.checkpoint_path = checkpoint;
  options.checkpoint_interval = 3000;
  const auto file_id = [&] {
    struct stat status {};
    return ::stat(checkpoint.c_str(), &status) == 0 ? static_cast<std::uint64_t>(status.st_ino) : 0;
  };
  bool asked_since_last_row = false;
  std::uint64_t last_file = 0;
  int checkpoints_seen = 0;
  options.before_checkpoint = [&] { asked_since_last_row = true; };
  options.hooks.record = [&](const SeriesRow& row) {
    if (const std::uint64_t now = file_id(); now != last_file) {
      ++checkpoints_seen;
      EXPECT_TRUE(asked_since_last_row) << "a checkpoint committed before row " << row.step
                                        << " without the outputs asked to write the rows before it";
      last_file = now;
    }
    asked_since_last_row = false;
  };
  run_triaxial_test(d, options);
  std::filesystem::remove(checkpoint);
  EXPECT_GT(checkpoints_seen, 3);
}

// Cut in the first compression, in the later compressions, and in the shear.
INSTANTIATE_TEST_SUITE_P(Cuts, Resume,
                         ::testing::Values(std::pair{static_cast<int>(StageId::first_compression),
                                                     static_cast<int>(StageId::first_compression)},
                                           std::pair{static_cast<int>(StageId::compression_to_bonding),
                                                     static_cast<int>(StageId::compression_to_confinement)},
                                           std::pair{static_cast<int>(StageId::shear),
                                                     static_cast<int>(StageId::shear)}));

TEST(TriaxialTest, AStopRequestCheckpointsThatStepAndTheResumedRunEqualsTheUninterruptedOne) {
  const CaseDescription d = small_case(20.0);
  RunOptions plain;
  plain.hooks.record_interval = 250;
  std::vector<SeriesRow> reference;
  run_triaxial_test(d, plain, &reference);
  // A recorded step in the middle of the shear.
  const std::int64_t middle =
      middle_of_stages(reference, static_cast<int>(StageId::shear), static_cast<int>(StageId::shear));
  std::int64_t stop_at = -1;
  for (const SeriesRow& row : reference)
    if (stop_at < 0 && row.stage == static_cast<int>(StageId::shear) && row.step >= middle) stop_at = row.step;
  ASSERT_GT(stop_at, 0);

  const std::filesystem::path checkpoint = scratch("stop.ckp");
  std::filesystem::remove(checkpoint);
  RunOptions stopping = plain;
  stopping.checkpoint_path = checkpoint;
  stopping.checkpoint_interval = 1'000'000'007;  // never reached: only the stop checkpoints
  std::int64_t last_recorded = -1;
  stopping.hooks.record = [&](const SeriesRow& row) { last_recorded = row.step; };
  stopping.hooks.stop_requested = [&] { return last_recorded >= stop_at; };
  std::vector<SeriesRow> before_stop;
  EXPECT_THROW(run_triaxial_test(d, stopping, &before_stop), RunStopped);
  ASSERT_TRUE(std::filesystem::exists(checkpoint));

  RunOptions resume = plain;
  resume.checkpoint_path = checkpoint;
  resume.checkpoint_interval = stopping.checkpoint_interval;
  std::int64_t resumed_from = -1;
  resume.resumed = [&](std::int64_t step, std::size_t) { resumed_from = step; };
  std::vector<SeriesRow> after_stop;
  run_triaxial_test(d, resume, &after_stop);
  std::filesystem::remove(checkpoint);
  EXPECT_EQ(resumed_from, stop_at);  // not a step earlier: nothing is computed twice
  std::vector<SeriesRow> joined;
  for (const SeriesRow& row : reference)
    if (row.step <= stop_at) joined.push_back(row);
  for (const SeriesRow& row : after_stop)
    if (row.step > stop_at) joined.push_back(row);
  expect_same_rows(reference, joined);
}

TEST(TriaxialTest, CaseFromAPreparedSampleEqualsTheCaseFromScratch) {
  const std::filesystem::path prepared = scratch("prepared.ckp");
  std::filesystem::remove(prepared);
  RunOptions options;
  options.hooks.record_interval = 500;
  options.prepared_sample_path = prepared;
  options.stop_after_preparation = true;
  run_triaxial_test(small_case(0.0), options);  // writes the prepared sample (Γ plays no part yet)
  ASSERT_TRUE(std::filesystem::exists(prepared));

  CaseDescription other = small_case(30.0);
  other.confining_pressure = 200e3;
  RunOptions from_sample;
  from_sample.hooks.record_interval = 500;
  from_sample.prepared_sample_path = prepared;
  std::vector<SeriesRow> reused, scratch_rows;
  const CaseSummary a = run_triaxial_test(other, from_sample, &reused);
  RunOptions plain;
  plain.hooks.record_interval = 500;
  const CaseSummary b = run_triaxial_test(other, plain, &scratch_rows);
  expect_same_rows(scratch_rows, reused);
  EXPECT_EQ(a.bonds_created, b.bonds_created);
  EXPECT_EQ(a.total_steps, b.total_steps);

  // A prepared sample of another preparation (different seed) is refused, not silently used.
  CaseDescription foreign = other;
  foreign.seed = 12;
  EXPECT_THROW(run_triaxial_test(foreign, from_sample), std::runtime_error);
  std::filesystem::remove(prepared);
}

// The shear at a Δt of its own (fidelity.shear_time_step_factor): every stage before it is the
// case at the preparation's c, bit for bit; the shear's clock runs on at the new Δt; the case cut in
// its shear resumes to the same bits (its saved clock counts in the shear's Δt).
TEST(TriaxialTest, AShearAtItsOwnTimeStepKeepsTheStagesBeforeItAndTheClock) {
  const CaseDescription base = small_case(20.0);
  CaseDescription own = base;
  own.fidelity.shear_time_step_factor = 0.45;
  EXPECT_EQ(own.preparation_canonical_text(), base.preparation_canonical_text());
  EXPECT_NE(own.case_canonical_text(), base.case_canonical_text());
  ASSERT_NEAR(own.shear_time_step() / base.time_step(), 1.5, 1e-12);

  RunOptions plain;
  plain.hooks.record_interval = 250;
  std::vector<SeriesRow> base_rows, rows;
  const CaseSummary base_summary = run_triaxial_test(base, plain, &base_rows);
  const CaseSummary summary = run_triaxial_test(own, plain, &rows);
  const auto shear = static_cast<int>(StageId::shear);
  const auto first_shear = [&](const std::vector<SeriesRow>& r) {
    return std::find_if(r.begin(), r.end(), [&](const SeriesRow& row) { return row.stage == shear; }) - r.begin();
  };
  const std::ptrdiff_t start = first_shear(rows);
  ASSERT_EQ(start, first_shear(base_rows));
  ASSERT_LT(start + 2, static_cast<std::ptrdiff_t>(rows.size()));
  for (std::ptrdiff_t k = 0; k <= start; ++k)  // up to the shear's first row, taken before its first step
    ASSERT_EQ(std::memcmp(&rows[k], &base_rows[k], sizeof(SeriesRow)), 0) << "row " << k;
  for (std::size_t k = 1; k < rows.size(); ++k) {
    if (rows[k].step == rows[k - 1].step) continue;  // a stage's last row and the next one's first
    const double dt = (rows[k].time - rows[k - 1].time) / static_cast<double>(rows[k].step - rows[k - 1].step);
    const double expected = static_cast<std::ptrdiff_t>(k) > start ? own.shear_time_step() : own.time_step();
    ASSERT_NEAR(dt / expected, 1.0, 1e-9) << "row " << k << " of stage " << rows[k].stage;
  }
  // The same strain in two thirds of the steps (rounding of the stop to a whole step aside).
  EXPECT_NEAR(static_cast<double>(summary.shear_steps) / static_cast<double>(base_summary.shear_steps), 1.0 / 1.5,
              1e-3);

  // Cut in the shear; resumed from the checkpoint of the shear's start (a state at the
  // preparation's Δt, continued at the shear's) and from one inside the shear.
  const auto cut_and_resume = [&](std::int64_t checkpoint_interval, bool from_inside) {
    const std::int64_t stop_at = middle_of_stages(rows, shear, shear);
    const test_support::Resumed resumed =
        test_support::cut_and_resume(own, plain, scratch("own-shear-step.ckp"), checkpoint_interval,
                                     [&](const SeriesRow& row) { return row.step >= stop_at; });
    if (from_inside)
      EXPECT_GT(resumed.resumed_from, rows[start].step);
    else
      EXPECT_EQ(resumed.resumed_from, rows[start].step);
    expect_same_rows(rows, resumed.rows);
  };
  cut_and_resume(0, false);                           // stage ends only
  cut_and_resume(own.shear_record_interval(), true);  // and at every shear row
}

TEST(TriaxialTest, CementedSampleIsStifferAndStrongerAndUncementedDenseSampleDilates) {
  std::vector<SeriesRow> uncemented_rows, cemented_rows, dense_rows;
  RunOptions options;
  options.hooks.record_interval = 100;
  const CaseSummary uncemented = run_triaxial_test(small_case(0.0), options, &uncemented_rows);
  const CaseSummary cemented = run_triaxial_test(small_case(40.0), options, &cemented_rows);
  EXPECT_GT(cemented.bonds_created, 0);
  EXPECT_GT(cemented.bonds_broken, 0);
  EXPECT_EQ(uncemented.bonds_created, 0);
  // Stronger: a higher peak deviator at the same σc.
  EXPECT_GT(cemented.peak_deviator_stress, uncemented.peak_deviator_stress);
  // Stiffer: a higher q at the same small strain (the first recorded shear rows).
  const auto q_at = [](const std::vector<SeriesRow>& rows, double strain) {
    for (const SeriesRow& r : rows)
      if (r.stage == static_cast<int>(StageId::shear) && r.axial_strain >= strain) return r.deviator_stress;
    return 0.0;
  };
  EXPECT_GT(q_at(cemented_rows, 0.005), q_at(uncemented_rows, 0.005));

  CaseDescription dense = small_case(0.0, DensityClass::medium_dense);
  dense.confining_pressure = 100e3;
  run_triaxial_test(dense, options, &dense_rows);
  double last_strain_v = 0.0, min_strain_v = 1.0;
  for (const SeriesRow& r : dense_rows) {
    if (r.stage != static_cast<int>(StageId::shear)) continue;
    last_strain_v = r.volumetric_strain;
    min_strain_v = std::min(min_strain_v, r.volumetric_strain);
  }
  // Dilation: εv ends below its value at the start of shear (0), contraction positive.
  EXPECT_LT(last_strain_v, 0.0) << "the dense uncemented sample should dilate";
}

/// σ3 = (σx + σy)/2 and σ1 = σ3 + q of a row (docs/model.md#analysis).
struct PeakState {
  double q, axial_strain, sigma1, sigma3, p;
};
PeakState peak_of(const std::vector<SeriesRow>& rows) {
  const SeriesRow* peak = nullptr;
  for (const SeriesRow& r : rows)
    if (r.stage == static_cast<int>(StageId::shear) && (!peak || r.deviator_stress > peak->deviator_stress)) peak = &r;
  const double sigma3 = 0.5 * (peak->sigma_x + peak->sigma_y);
  return {peak->deviator_stress, peak->axial_strain, sigma3 + peak->deviator_stress, sigma3, peak->mean_stress};
}

/// A cemented medium dense sample: a sharp early peak, softening after it (docs/model.md#reference-study), sheared
/// far enough for the peak to be confirmed well before the end.
CaseDescription softening_case() {
  CaseDescription d = small_case(40.0, DensityClass::medium_dense);
  d.fidelity.final_axial_strain = 0.2;
  return d;
}

// docs/early-stop.md: the shear stopped after its peak is the full shear's first rows, bit for bit,
// so its peak is the full run's; it takes fewer steps and has no critical state.
TEST(TriaxialTest, StoppedAfterThePeakItTakesFewerStepsAndGivesTheSamePeakBitForBit) {
  const std::filesystem::path prepared = scratch("early-stop.prepared");
  std::filesystem::remove(prepared);
  RunOptions options;
  options.hooks.record_interval = 100;
  options.prepared_sample_path = prepared;
  CaseDescription full = softening_case();
  CaseDescription early = full;
  early.fidelity.shear_stop = ShearStop::after_peak;
  std::vector<SeriesRow> full_rows, early_rows;
  const CaseSummary a = run_triaxial_test(full, options, &full_rows);    // writes the prepared sample
  const CaseSummary b = run_triaxial_test(early, options, &early_rows);  // starts from it
  std::filesystem::remove(prepared);

  EXPECT_TRUE(a.reached_final_strain);
  ASSERT_FALSE(b.reached_final_strain) << "the peak was not confirmed before εa = " << full.fidelity.final_axial_strain;
  EXPECT_LT(b.shear_steps, a.shear_steps);
  EXPECT_EQ(a.total_steps - b.total_steps, a.shear_steps - b.shear_steps);
  EXPECT_LT(b.shear_end_strain, full.fidelity.final_axial_strain);

  // The stopped series is a prefix of the full one, bit for bit.
  ASSERT_LT(early_rows.size(), full_rows.size());
  for (std::size_t k = 0; k < early_rows.size(); ++k)
    ASSERT_EQ(std::memcmp(&early_rows[k], &full_rows[k], sizeof(SeriesRow)), 0) << "row " << k;

  // The same peak: q, εa, σ1, σ3, p, as bits.
  const PeakState pa = peak_of(full_rows), pb = peak_of(early_rows);
  EXPECT_EQ(std::memcmp(&pa, &pb, sizeof(PeakState)), 0);
  EXPECT_EQ(std::memcmp(&a.peak_deviator_stress, &b.peak_deviator_stress, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.peak_axial_strain, &b.peak_axial_strain, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.peak_mean_stress, &b.peak_mean_stress, sizeof(double)), 0);
  EXPECT_EQ(a.peak_deviator_stress, pa.q);

  // The rule, replayed on the stopped series, confirms the peak at its last row and not before.
  PeakWatch watch;
  std::size_t confirmed_at = 0, shear_row = 0;
  for (const SeriesRow& r : early_rows) {
    if (r.stage != static_cast<int>(StageId::shear)) continue;
    if (watch.add(r.axial_strain, r.deviator_stress) && confirmed_at == 0) confirmed_at = shear_row;
    ++shear_row;
  }
  EXPECT_EQ(confirmed_at, shear_row - 1);

  // No critical state for the stopped one (NaN, not an average over part of a window).
  EXPECT_TRUE(std::isfinite(a.critical_mean_stress) && std::isfinite(a.critical_void_ratio));
  for (const double value : {b.critical_mean_stress, b.critical_deviator_stress, b.critical_void_ratio,
                             b.critical_q_slope, b.critical_e_slope})
    EXPECT_TRUE(std::isnan(value));
}

// A stopped shear cut and resumed from its checkpoint stops at the same row: the rule's state is
// rebuilt from the checkpoint's rows.
TEST(TriaxialTest, AShearStoppedAfterThePeakResumesToTheSameStop) {
  const std::filesystem::path prepared = scratch("early-resume.prepared");
  const std::filesystem::path checkpoint = scratch("early-resume.ckp");
  std::filesystem::remove(prepared);
  std::filesystem::remove(checkpoint);
  CaseDescription d = softening_case();
  d.fidelity.shear_stop = ShearStop::after_peak;
  RunOptions plain;
  plain.hooks.record_interval = 100;
  plain.prepared_sample_path = prepared;
  std::vector<SeriesRow> reference;
  const CaseSummary expected = run_triaxial_test(d, plain, &reference);
  ASSERT_FALSE(expected.reached_final_strain);

  // Cut in the shear, after its peak but before the stop.
  std::int64_t peak_step = 0;
  for (const SeriesRow& r : reference)
    if (r.stage == static_cast<int>(StageId::shear) && r.deviator_stress == expected.peak_deviator_stress)
      peak_step = r.step;
  const std::int64_t stop_at = (peak_step + reference.back().step) / 2;
  const test_support::Resumed resumed = test_support::cut_and_resume(
      d, plain, checkpoint, 300,
      [&](const SeriesRow& row) { return row.stage == static_cast<int>(StageId::shear) && row.step >= stop_at; });
  const CaseSummary& got = resumed.summary;
  std::filesystem::remove(prepared);
  expect_same_rows(reference, resumed.rows);
  EXPECT_EQ(got.total_steps, expected.total_steps);
  EXPECT_EQ(got.shear_steps, expected.shear_steps);
  EXPECT_EQ(std::memcmp(&got.peak_deviator_stress, &expected.peak_deviator_stress, sizeof(double)), 0);
}

// Synthetic shear rows: the critical state is the mean over the last 10% of final_axial_strain
// when the shear got there, and NaN when it stopped before (even inside that window).
TEST(SummarizeShear, CriticalStateOnlyWhenTheShearReachedItsFinalStrain) {
  const auto shear = [](double end_strain) {
    std::vector<SeriesRow> rows;
    for (int k = 0; k <= 50; ++k) {
      SeriesRow r;
      r.stage = static_cast<int>(StageId::shear);
      r.step = 1000 + 10 * k;
      r.axial_strain = end_strain * k / 50.0;
      r.deviator_stress = k == 10 ? 2e5 : 1e5;
      r.mean_stress = 1.5e5;
      r.void_ratio = 0.7;
      rows.push_back(r);
    }
    return rows;
  };
  const CaseSummary full = summarize_shear(shear(0.2), 0.2);
  EXPECT_TRUE(full.reached_final_strain);
  EXPECT_EQ(full.critical_mean_stress, 1.5e5);
  EXPECT_EQ(full.critical_deviator_stress, 1e5);
  EXPECT_EQ(full.critical_void_ratio, 0.7);
  EXPECT_EQ(full.peak_deviator_stress, 2e5);
  EXPECT_EQ(full.shear_steps, 500);
  const CaseSummary stopped = summarize_shear(shear(0.19), 0.2);  // stopped inside [0.18, 0.2]
  EXPECT_FALSE(stopped.reached_final_strain);
  EXPECT_EQ(stopped.peak_deviator_stress, 2e5);
  EXPECT_EQ(stopped.shear_end_strain, 0.19);
  EXPECT_TRUE(std::isnan(stopped.critical_mean_stress));
  EXPECT_TRUE(std::isnan(stopped.critical_void_ratio));
  EXPECT_TRUE(std::isnan(stopped.critical_q_slope));
}

}  // namespace
}  // namespace triax
