// `[protocol] preparation_rotation` (docs/model.md#rotation): the stages before the shear run a
// rotating scene, the shear a locked one; the option enters the key only when set; a rotating run
// cut in a rotating stage or in the shear resumes to the same bits; rotation makes the frictional
// (loose) preparation denser.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/protocol/stage_plan.h"
#include "engine/protocol/triaxial_run.h"
#include "tests/engine/protocol/cut_and_resume.h"

namespace triax {
namespace {

/// A fast case: few spheres, short stages, a fast shear to 4% strain.
CaseDescription rotating_case() {
  CaseDescription d;
  d.name = "rotating";
  d.density = DensityClass::loose;
  d.generation_friction = 0.3;
  d.bond_strength = 20.0;
  d.confining_pressure = 100e3;
  d.seed = 11;
  d.preparation_rotation = true;
  d.initial_solid_fraction = 0.55;  // a denser gas: rotating spheres jam late, and this jams sooner
  d.fidelity.preset = "test";
  d.fidelity.particle_count = 300;
  d.fidelity.time_step_factor = 0.3;
  d.fidelity.shear_strain_rate = 2e-3;
  d.fidelity.final_axial_strain = 0.04;
  d.fidelity.first_compression_min_steps = 1000;
  d.fidelity.first_compression_max_steps = 100000;
  d.fidelity.preparation_inertial_number = 1e-2;
  d.fidelity.equilibration_steps = 1000;
  return d;
}

using test_support::scratch;

TEST(PreparationRotation, EveryStageBeforeTheShearRotatesAndTheShearDoesNot) {
  CaseDescription d = rotating_case();
  for (const StagePlan& row : plan_stages(d))
    EXPECT_EQ(row.rotation, row.stage != StageId::shear) << stage_name(row.stage);
  d.preparation_rotation = false;
  for (const StagePlan& row : plan_stages(d)) EXPECT_FALSE(row.rotation) << stage_name(row.stage);
}

TEST(PreparationRotation, OnlyARotatingPreparationAddsToTheKey) {
  CaseDescription d = rotating_case();
  d.preparation_rotation = false;
  const std::string locked = preparation_key_text(d);
  EXPECT_EQ(locked.find("rotation"), std::string::npos);
  d.preparation_rotation = true;
  EXPECT_EQ(preparation_key_text(d), locked + "preparation_rotation=true\n");
  EXPECT_NE(case_key(d), [&] {
    CaseDescription other = d;
    other.preparation_rotation = false;
    return case_key(other);
  }());
}

/// Cut at the first recorded row at or after the middle of `stage` of the uninterrupted run's
/// `reference` rows, resume from the checkpoint: the rows are those of the uninterrupted run, bit
/// for bit.
void expect_resumes_to_the_same_bits(const CaseDescription& d, const std::vector<SeriesRow>& reference,
                                     const CaseSummary& expected, StageId stage) {
  RunOptions plain;
  plain.hooks.record_interval = 250;
  std::int64_t first = -1, last = -1;
  for (const SeriesRow& r : reference)
    if (r.stage == static_cast<int>(stage)) {
      if (first < 0) first = r.step;
      last = r.step;
    }
  ASSERT_GT(first, 0);
  const std::int64_t stop_at = (first + last) / 2;

  const test_support::Resumed resumed = test_support::cut_and_resume(
      d, plain, scratch("rotation-resume.ckp"), 500, [&](const SeriesRow& row) { return row.step >= stop_at; });
  const CaseSummary& got = resumed.summary;
  const std::vector<SeriesRow>& merged = resumed.rows;
  ASSERT_EQ(merged.size(), reference.size()) << stage_name(stage);
  for (std::size_t k = 0; k < merged.size(); ++k)
    ASSERT_EQ(std::memcmp(&merged[k], &reference[k], sizeof(SeriesRow)), 0)
        << stage_name(stage) << ": row " << k << " step " << reference[k].step;
  EXPECT_EQ(got.total_steps, expected.total_steps);
  EXPECT_EQ(got.bonds_created, expected.bonds_created);
}

// A checkpoint of a rotating stage carries the spins; one taken in the shear (or at the end of the
// last rotating stage) continues with rotations locked, as the uninterrupted run does.
TEST(PreparationRotation, CutInARotatingStageOrInTheShearTheRunResumesToTheSameBits) {
  const CaseDescription d = rotating_case();
  RunOptions plain;
  plain.hooks.record_interval = 250;
  std::vector<SeriesRow> reference;
  const CaseSummary expected = run_triaxial_test(d, plain, &reference);
  expect_resumes_to_the_same_bits(d, reference, expected, StageId::compression_to_bonding);
  expect_resumes_to_the_same_bits(d, reference, expected, StageId::shear);
}

// Rotating frictional spheres jam denser than sliding-only ones (Agnolin & Roux 2007; the
// side-by-side LAMMPS compression of issue 17's measurements: about 0.13 in e at μ = 0.3).
TEST(PreparationRotation, RotationMakesTheFrictionalPreparationDenser) {
  const auto void_ratio_at_bonding = [](bool rotation) {
    CaseDescription d = rotating_case();
    d.preparation_rotation = rotation;
    const std::filesystem::path prepared = scratch(rotation ? "rotating.ckp" : "locked.ckp");
    std::filesystem::remove(prepared);
    RunOptions options;
    options.hooks.record_interval = 500;
    options.prepared_sample_path = prepared;
    options.stop_after_preparation = true;
    std::vector<SeriesRow> rows;
    run_triaxial_test(d, options, &rows);
    std::filesystem::remove(prepared);
    return rows.back().void_ratio;
  };
  const double locked = void_ratio_at_bonding(false), rotating = void_ratio_at_bonding(true);
  EXPECT_LT(rotating, locked - 0.02) << "locked " << locked << ", rotating " << rotating;
}

}  // namespace
}  // namespace triax
