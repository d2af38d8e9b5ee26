// End-to-end runs of small triaxial tests: resume from a checkpoint gives the same bits as an
// uninterrupted run; the physical trends a user checks first.
#include "engine/protocol/triaxial_test.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <unistd.h>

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
  d.fidelity.shear_strain_rate = 2e-3;
  d.fidelity.final_axial_strain = 0.08;
  d.fidelity.first_compression_min_steps = 1000;
  d.fidelity.first_compression_max_steps = 40000;
  d.fidelity.preparation_inertial_number = 1e-2;
  d.fidelity.equilibration_steps = 1000;
  return d;
}

struct Interrupt {};

std::filesystem::path scratch(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("triax-test-" + std::to_string(::getpid()) + "-" + name);
}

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

  const std::filesystem::path checkpoint = scratch("resume.ckp");
  std::filesystem::remove(checkpoint);
  RunOptions cut = plain;
  cut.checkpoint_path = checkpoint;
  cut.checkpoint_interval = 3000;
  const std::int64_t stop_at = middle_of_stages(reference, GetParam().first, GetParam().second);
  ASSERT_GT(stop_at, 0);
  cut.hooks.record = [&](const SeriesRow& row) {
    if (row.step >= stop_at) throw Interrupt{};
  };
  EXPECT_THROW(run_triaxial_test(d, cut), Interrupt);
  ASSERT_TRUE(std::filesystem::exists(checkpoint));

  RunOptions resume = plain;
  resume.checkpoint_path = checkpoint;
  resume.checkpoint_interval = 3000;
  std::int64_t resumed_from = -1;
  resume.resumed = [&](std::int64_t step) { resumed_from = step; };
  std::vector<SeriesRow> rows;
  const CaseSummary got = run_triaxial_test(d, resume, &rows);
  EXPECT_GT(resumed_from, 0);
  EXPECT_LE(resumed_from, stop_at);
  std::filesystem::remove(checkpoint);
  // The resumed run re-records the rows after its checkpoint; keep the first copy of each step.
  std::vector<SeriesRow> merged;
  for (const SeriesRow& r : rows)
    if (merged.empty() || r.step > merged.back().step || r.stage != merged.back().stage) merged.push_back(r);
  expect_same_rows(reference, merged);
  EXPECT_EQ(got.total_steps, expected.total_steps);
  EXPECT_EQ(got.bonds_created, expected.bonds_created);
  EXPECT_EQ(got.bonds_broken, expected.bonds_broken);
  EXPECT_EQ(std::memcmp(&got.peak_deviator_stress, &expected.peak_deviator_stress, sizeof(double)), 0);
}

// Cut in the first compression, in the later compressions, and in the shear.
INSTANTIATE_TEST_SUITE_P(Cuts, Resume,
                         ::testing::Values(std::pair{static_cast<int>(StageId::first_compression),
                                                     static_cast<int>(StageId::first_compression)},
                                           std::pair{static_cast<int>(StageId::compression_to_bonding),
                                                     static_cast<int>(StageId::compression_to_confinement)},
                                           std::pair{static_cast<int>(StageId::shear), static_cast<int>(StageId::shear)}));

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

}  // namespace
}  // namespace triax
