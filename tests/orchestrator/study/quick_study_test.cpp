// The README's first run, studies/quick.toml, is quasi-static and gives curves fine enough to
// locate a peak: its knobs checked against the rules the run itself applies (the inertial number
// the shear warns above, docs/model.md#periodic-cell-and-stress; the rows a shear records), with
// no run.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "engine/protocol/peak_confirmation.h"
#include "engine/protocol/servo.h"
#include "engine/protocol/stage_loop.h"
#include "orchestrator/study/stage_graph.h"
#include "orchestrator/study/study_file.h"

namespace triax {
namespace {

const std::filesystem::path kQuickStudy = std::filesystem::path(TRIAX_SOURCE_DIR) / "studies" / "quick.toml";

TEST(QuickStudy, EveryShearStartsQuasiStatic) {
  const StageGraph graph = expand(read_study_file(kQuickStudy));
  const auto cases = graph.of_kind(NodeKind::triaxial_case);
  ASSERT_EQ(cases.size(), 8u);
  for (const StageNode* node : cases) {
    const CaseDescription& d = *node->description;
    // The shear starts at p = σc, where I = ε̇ d_mean sqrt(ρ/p) is largest (p grows with q).
    const double quasi_static_rate = strain_rate_for_inertial_number(kQuasiStaticInertialNumber, d.confining_pressure,
                                                                     d.material.density, d.psd.mean_diameter());
    EXPECT_LE(d.fidelity.shear_strain_rate, quasi_static_rate)
        << node->label << ": I = "
        << d.fidelity.shear_strain_rate * d.psd.mean_diameter() * std::sqrt(d.material.density / d.confining_pressure);
    // A margin for the sample's own mean diameter and the lateral servo's rates: I ≤ 0.9e-3.
    EXPECT_LE(d.fidelity.shear_strain_rate, 0.9 * quasi_static_rate) << node->label;
  }
}

TEST(QuickStudy, EveryShearRecordsAtLeastTheMinimumRows) {
  const StageGraph graph = expand(read_study_file(kQuickStudy));
  for (const StageNode* node : graph.of_kind(NodeKind::triaxial_case)) {
    const CaseDescription& d = *node->description;
    // The earliest end of a shear: its final strain, or for a stop after the peak its minimum strain.
    const double earliest_end = d.fidelity.shear_stop == ShearStop::after_peak
                                    ? std::min(d.fidelity.final_axial_strain, PeakConfirmation{}.minimum_strain)
                                    : d.fidelity.final_axial_strain;
    EXPECT_GE(earliest_end / d.shear_record_strain, kMinimumShearRows) << node->label;
  }
}

}  // namespace
}  // namespace triax
