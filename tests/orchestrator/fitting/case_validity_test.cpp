// The validity rules of docs/analysis.md on constructed shears: a stopped shear, a study asking
// for peaks only, a spiking curve, a drifting end window, a peak at the first rows or at the end
// each give their reason; a clean curve gives none.
#include "orchestrator/fitting/case_validity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

namespace triax::fitting {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

/// A shear to `final_strain` recorded every 0.001: q rises linearly to 1 MPa at εa = 0.05, then
/// stays at 0.8 MPa (a peak at 0.05, then a plateau); every row's q comes from this closed form.
CaseEvidence clean_case(double final_strain = 0.3) {
  CaseEvidence e;
  e.final_axial_strain = final_strain;
  e.record_strain = 0.001;
  const int rows = static_cast<int>(std::lround(final_strain / 0.001));
  for (int k = 0; k <= rows; ++k) {
    const double strain = 0.001 * k;
    const double q = strain <= 0.05 ? 1e6 * strain / 0.05 : 0.8e6;
    e.curve.push_back({strain, q});
  }
  e.peak_q_pa = 1e6;
  e.peak_axial_strain = 0.05;
  e.critical_q_pa = 0.8e6;
  e.critical_q_slope_pa = 0.0;
  e.critical_e_slope = 0.0;
  return e;
}

std::string rule_for(const std::vector<CaseWarning>& warnings, const std::string& affects) {
  for (const CaseWarning& w : warnings)
    if (w.affects == affects && w.invalidates) return w.rule;
  return {};
}

TEST(CaseValidity, CleanShearHasNoWarning) {
  const auto warnings = judge_case(clean_case());
  EXPECT_TRUE(warnings.empty()) << warnings.front().message;
  EXPECT_TRUE(std::isnan(first_spike_strain(clean_case().curve)));
}

TEST(CaseValidity, StudyAskingForPeaksOnlyHasNoCriticalState) {
  CaseEvidence e = clean_case();
  e.critical_state_asked = false;
  const auto warnings = judge_case(e);
  EXPECT_EQ(rule_for(warnings, "critical_state"), "not_asked");
  EXPECT_EQ(rule_for(warnings, "peak"), "");
}

TEST(CaseValidity, ShearStoppedBeforeItsFinalStrainHasNoCriticalState) {
  CaseEvidence e = clean_case();
  e.curve.resize(120);  // stopped at εa = 0.119 (after its peak), final strain 0.3
  e.critical_q_pa = e.critical_q_slope_pa = e.critical_e_slope = nan;
  const auto warnings = judge_case(e);
  EXPECT_EQ(rule_for(warnings, "critical_state"), "stopped_early");
  EXPECT_NE(warnings.front().message.find("0.119"), std::string::npos) << warnings.front().message;
  EXPECT_EQ(rule_for(warnings, "peak"), "");
}

TEST(CaseValidity, LockedColumnSpikeRefusesItsPeakAndCriticalState) {
  CaseEvidence e = clean_case(0.46);
  // From εa = 0.40 q climbs to 5 × the plateau (a column locks); the peak is taken there.
  for (CurvePoint& p : e.curve)
    if (p.axial_strain >= 0.40) p.q_pa = 0.8e6 * (1.0 + 4.0 * (p.axial_strain - 0.40) / 0.06);
  e.peak_q_pa = 4e6;
  e.peak_axial_strain = 0.46;
  e.critical_q_pa = 3e6;
  // q first exceeds 2 × the plateau (the median of the preceding 0.05) where 1 + 4 (ε − 0.4)/0.06 > 2.
  const double expected = 0.40 + 0.06 / 4.0;
  EXPECT_NEAR(first_spike_strain(e.curve), expected, 0.0011);
  const auto warnings = judge_case(e);
  EXPECT_EQ(rule_for(warnings, "peak"), "q_spike");
  EXPECT_EQ(rule_for(warnings, "critical_state"), "q_spike");
}

TEST(CaseValidity, FluctuationsBelowTheSpikeRatioAreNoSpike) {
  CaseEvidence e = clean_case();
  // Every tenth row 1.6 × the plateau: the largest ratio measured before a column locks.
  for (std::size_t k = 60; k < e.curve.size(); k += 10) e.curve[k].q_pa = 1.6 * 0.8e6;
  EXPECT_TRUE(std::isnan(first_spike_strain(e.curve)));
}

TEST(CaseValidity, DriftingEndWindowIsNotStationary) {
  CaseEvidence e = clean_case();
  // Window 0.03 of strain: dq/dεa = 4 MPa changes q by 0.12 MPa = 15% of 0.8 MPa (limit 10%).
  e.critical_q_slope_pa = 4e6;
  EXPECT_EQ(rule_for(judge_case(e), "critical_state"), "not_stationary");
  // 2 MPa: 0.06 MPa = 7.5%, stationary.
  e.critical_q_slope_pa = 2e6;
  EXPECT_EQ(rule_for(judge_case(e), "critical_state"), "");
  // de/dεa = 0.5 changes e by 0.015 over the window (limit 0.01).
  e.critical_e_slope = 0.5;
  EXPECT_EQ(rule_for(judge_case(e), "critical_state"), "not_stationary");
}

TEST(CaseValidity, PeakInTheFirstRowsIsNotLocated) {
  CaseEvidence e = clean_case();
  e.peak_axial_strain = 0.002;  // the second row after the start, rows 0.001 apart
  EXPECT_EQ(rule_for(judge_case(e), "peak"), "peak_unresolved");
  // Recorded every 1000 steps on an old database: the step comes from the curve itself.
  CaseEvidence coarse = clean_case();
  coarse.record_strain = 0.0;
  coarse.curve.clear();
  for (int k = 0; k <= 10; ++k) coarse.curve.push_back({0.03 * k, k == 1 ? 1e6 : 0.8e6});
  coarse.peak_axial_strain = 0.03;
  EXPECT_EQ(rule_for(judge_case(coarse), "peak"), "peak_unresolved");
}

TEST(CaseValidity, StillRisingAtTheEndIsNoPeak) {
  CaseEvidence e = clean_case();
  for (CurvePoint& p : e.curve) p.q_pa = 1e6 * p.axial_strain;  // hardening to the end
  e.peak_axial_strain = e.curve.back().axial_strain;
  e.peak_q_pa = e.curve.back().q_pa;
  EXPECT_EQ(rule_for(judge_case(e), "peak"), "peak_at_end");
  e.peak_axial_strain = e.curve[e.curve.size() - 2].axial_strain;  // one row before the end: still rising
  EXPECT_EQ(rule_for(judge_case(e), "peak"), "peak_at_end");
  e.peak_axial_strain = e.curve[e.curve.size() - 4].axial_strain;  // 3 rows before: located
  EXPECT_EQ(rule_for(judge_case(e), "peak"), "");
}

}  // namespace
}  // namespace triax::fitting
