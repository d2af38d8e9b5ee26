// Runs at the extremes of the model's range (docs/stability.md), each a small case through the
// protocol with a physical check: the lowest confining pressure (10 kPa) and the highest (10 MPa,
// with the strongest bonds, Γ = 100 J/m²) held by the servo; a Γ = 100 sample carrying tension
// that an uncemented one cannot; a shear to 60% axial strain that leaves a valid cell and a
// complete neighbour list; the quasi-static warning when the shear is too fast for σc.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "engine/observables/observables.h"
#include "tests/engine/scenes.h"
#include "tests/engine/stability/stability_scenes.h"

namespace triax {
namespace {

/// Largest |σx − σc|/σc and |σy − σc|/σc over the shear rows past `from_strain`.
double worst_lateral_error(const std::vector<SeriesRow>& shear, double sigma, double from_strain) {
  double worst = 0.0;
  for (const SeriesRow& r : shear)
    if (r.axial_strain >= from_strain)
      worst = std::max({worst, std::abs(r.sigma_x - sigma) / sigma, std::abs(r.sigma_y - sigma) / sigma});
  return worst;
}

TEST(Extremes, LowestConfiningPressureIsHeldUncemented) {
  CaseDescription d = test::extreme_case(0.0, 10e3, 0.03);
  d.fidelity.shear_strain_rate = 1e-4;  // 1/s; I ≈ 1e-2 at 10 kPa
  test::FinishedCase run;
  test::run_case(d, "low-pressure", run, 100);
  const auto shear = test::shear_rows(run.rows);
  ASSERT_GT(shear.size(), 10u);
  EXPECT_NEAR(shear.back().axial_strain, 0.03, 1e-3);
  EXPECT_LT(worst_lateral_error(shear, d.confining_pressure, 0.005), 0.05);
  EXPECT_GT(shear.back().deviator_stress, 0.0);  // sheared, not floating
  EXPECT_GT(shear.back().contacts, 300);
}

TEST(Extremes, HighestConfiningPressureWithStrongestBondsIsHeld) {
  CaseDescription d = test::extreme_case(100.0, 10e6, 0.05);
  d.fidelity.shear_strain_rate = 2e-4;  // 1/s; I ≈ 7e-4 at 10 MPa
  test::FinishedCase run;
  test::run_case(d, "high-pressure", run, 100);
  const auto shear = test::shear_rows(run.rows);
  ASSERT_GT(shear.size(), 10u);
  EXPECT_NEAR(shear.back().axial_strain, 0.05, 1e-3);
  EXPECT_LT(worst_lateral_error(shear, d.confining_pressure, 0.01), 0.02);
  EXPECT_GT(run.summary.bonds_created, 300);
  EXPECT_GT(shear.back().bonds_intact, 0);
  EXPECT_GT(run.summary.peak_deviator_stress, 0.5 * d.confining_pressure);
  // Far below the blow-up watch's overlap bound.
  const auto state = run.final_state<BondedHertzMindlin::History>();
  double worst = 0.0;
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(d.material, 0.3, d.damping_beta(), 100.0)};
  const Simulation<BondedHertzMindlin> sim(state, law,
                                           SimulationConfig{d.time_step(), 0.05 * d.psd.min_diameter(), 1, true});
  sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3&, double overlap, const auto&) {
    worst = std::max(worst, overlap / (sim.radius(i) + sim.radius(j)));
  });
  EXPECT_GT(worst, 0.01);
  EXPECT_LT(worst, 0.5 * BlowUpBounds{}.overlap_ratio);
}

/// The sample of `d` at the end of its (short) shear pulled isotropically by the servo towards a
/// mean tension `tension` (Pa, > 0) for `steps` steps; returns the last mean stress (Pa,
/// compression positive) and the worst |σkk + tension| over the last quarter.
template <class Law>
std::pair<double, double> pull(const CaseDescription& d, const SimulationState<typename Law::History>& state,
                               const Law& law, double tension, int steps) {
  Simulation<Law> sim(state, law, SimulationConfig{d.time_step(), 0.05 * d.psd.min_diameter(), 1, true});
  ServoSettings settings;
  settings.max_strain_rate =
      strain_rate_for_inertial_number(1e-2, d.bonding_pressure, d.material.density, d.psd.mean_diameter());
  settings.integral_time = 200.0 * d.time_step();
  CellServo servo({AxisControl::stress(-tension), AxisControl::stress(-tension), AxisControl::stress(-tension)},
                  settings);
  double worst = 0.0;
  for (int s = 0; s < steps; ++s) {
    sim.step();
    sim.set_true_strain_rates(servo.update(sim.contact_stress(), sim.affine_stiffness(), d.time_step()));
    if constexpr (Simulation<Law>::kCanBreak) sim.take_breaks();
    if (s >= 3 * steps / 4)
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(sim.contact_stress()[k] + tension));
  }
  return {observe(sim, d.material).mean_stress, worst};
}

TEST(Extremes, StrongestBondsCarryTensionAnUncementedSampleCannot) {
  const double tension = 20e3;  // Pa
  CaseDescription d = test::extreme_case(100.0, 80e3, 0.002);
  test::FinishedCase bonded_run;
  test::run_case(d, "tension-bonded", bonded_run);
  const BondedHertzMindlin bonded{BondedHertzMindlin::Params::from(d.material, 0.3, d.damping_beta(), 100.0)};
  const auto [bonded_stress, bonded_error] =
      pull(d, bonded_run.final_state<BondedHertzMindlin::History>(), bonded, tension, 8000);
  EXPECT_NEAR(bonded_stress, -tension, 0.02 * tension);
  EXPECT_LT(bonded_error, 0.05 * tension) << "the tension is not held";

  d.bond_strength = 0.0;
  test::FinishedCase plain_run;
  test::run_case(d, "tension-plain", plain_run);
  const HertzMindlin plain{HertzMindlin::Params::from(d.material, 0.3, d.damping_beta())};
  const auto [plain_stress, plain_error] =
      pull(d, plain_run.final_state<HertzMindlin::History>(), plain, tension, 8000);
  EXPECT_GE(plain_stress, 0.0);  // Hertz contacts only push: the sample comes apart
}

// 600 spheres: the cell ends 1.07 mm ≈ 3 largest diameters high. With 300 (2.5 diameters at 60%)
// a column of spheres locks between its periodic images from εa ≈ 0.47: σz climbs from 0.4 to
// 18 MPa at σx = σy = 100 kPa and the blow-up watch ends the run at α/(Ri+Rj) = 0.1
// (docs/stability.md).
TEST(Extremes, ShearToSixtyPercentLeavesAValidCellAndACompleteNeighbourList) {
  CaseDescription d = test::extreme_case(20.0, 100e3, 0.6);
  d.fidelity.particle_count = 600;
  test::FinishedCase run;
  test::run_case(d, "sixty-percent", run, 500);
  const auto shear = test::shear_rows(run.rows);
  ASSERT_FALSE(shear.empty());
  EXPECT_NEAR(shear.back().axial_strain, 0.6, 1e-3);
  EXPECT_LT(shear.back().sigma_z, 10.0 * d.confining_pressure);  // no column locked along z
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(d.material, 0.3, d.damping_beta(), 20.0)};
  Simulation<BondedHertzMindlin> sim(run.final_state<BondedHertzMindlin::History>(), law,
                                     SimulationConfig{d.time_step(), 0.05 * d.psd.min_diameter(), 1, true});
  sim.set_true_strain_rates({0.0, 0.0, d.fidelity.shear_strain_rate});
  for (int check = 0; check <= 10; ++check) {
    if (check > 0) sim.run(50);
    const Vec3& edges = sim.cell().edges();
    for (int k = 0; k < 3; ++k) EXPECT_GE(edges[k], 2.0 * sim.interaction_range()) << "edge " << k;
    EXPECT_LT(edges.z, 0.6 * edges.x);  // really flattened: e^(−0.6) against a lateral growth
    // Every touching pair the brute-force nearest-image search finds is listed, same overlap.
    std::map<std::pair<std::size_t, std::size_t>, double> listed;
    sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3&, double overlap, const auto&) {
      listed[{std::min<std::size_t>(i, j), std::max<std::size_t>(i, j)}] = overlap;
    });
    std::vector<Vec3> positions(sim.size());
    std::vector<double> radii(sim.size());
    for (std::size_t i = 0; i < sim.size(); ++i) {
      positions[i] = sim.position(i);
      radii[i] = sim.radius(i);
    }
    std::size_t touching = 0;
    for (const test::BrutePair& p : test::brute_force_pairs(positions, radii, edges, 0.0)) {
      ++touching;
      const auto it = listed.find({p.i, p.j});
      ASSERT_NE(it, listed.end()) << "check " << check << ": touching pair (" << p.i << ", " << p.j << ") not listed";
      EXPECT_NEAR(it->second, p.overlap, 1e-15);
    }
    EXPECT_GT(touching, 400u);
  }
}

/// The quasi-static warnings of a run of `d` (stage_loop.h gives one per stage at most).
int quasi_static_warnings(const CaseDescription& d) {
  int count = 0;
  RunOptions options;
  options.hooks.record_interval = 100;
  options.hooks.warning = [&](const std::string& w) { count += w.find("no longer quasi-static") != std::string::npos; };
  run_triaxial_test(d, options);
  return count;
}

TEST(Extremes, ShearTooFastForTheConfiningPressureIsWarnedOnce) {
  // docs/model.md#periodic-cell-and-stress: I = ε̇ d_mean sqrt(ρ/p), quasi-static while I ≲ 1e-3. At 10 kPa, ε̇ = 1e-3
  // 1/s gives I ≈ 0.1; at 10 MPa, ε̇ = 1e-4 1/s gives I ≈ 4e-4.
  CaseDescription fast = test::extreme_case(0.0, 10e3, 0.01);
  fast.fidelity.shear_strain_rate = 1e-3;
  EXPECT_EQ(quasi_static_warnings(fast), 1);
  CaseDescription slow = test::extreme_case(0.0, 10e6, 0.01);
  slow.fidelity.shear_strain_rate = 1e-4;
  EXPECT_EQ(quasi_static_warnings(slow), 0);
}

}  // namespace
}  // namespace triax
