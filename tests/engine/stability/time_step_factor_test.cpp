// The time-step factor c (Δt = c·Δt_R, docs/model.md#time-step) on the stiffest scene of the model's range:
// σc = 10 MPa, Γ = 100 J/m², a small medium dense sample prepared by the protocol and sheared a
// little (docs/stability.md has the scan, `triax stability`: unstable from c ≈ 0.85 there).
// Well inside the bound the protocol's shear is stable and its stress follows a 3× finer step;
// well beyond it the run blows up and the engine says so.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include "tests/engine/stability/stability_scenes.h"

namespace triax {
namespace {

using State = SimulationState<BondedHertzMindlin::History>;

class StiffestScene : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    description_ = new CaseDescription(test::extreme_case(100.0, 10e6, 0.03));
    test::FinishedCase prepared;
    test::run_case(*description_, "stiffest", prepared);
    state_ = new State(prepared.final_state<BondedHertzMindlin::History>());
  }
  static void TearDownTestSuite() {
    delete state_;
    delete description_;
  }

  struct Shear {
    std::optional<std::string> blow_up;
    std::int64_t steps = 0;
    double axial_stress = 0.0;   ///< σz at the end, Pa
    double lateral_error = 0.0;  ///< largest |σx,y − σc|/σc over the second half
    double overlap_ratio = 0.0;  ///< largest α/(Ri+Rj) at the end
  };

  /// The protocol's shear (servo, damping, friction) over Δεa = `strain` at Δt = c·Δt_R.
  static Shear shear(double factor, double strain) {
    CaseDescription d = *description_;
    d.fidelity.shear_strain_rate = 1e-4;  // 1/s, the paper's; quasi-static at 10 MPa (I ≈ 4e-4)
    const double dt = factor * test::rayleigh_time_of(d);
    const BondedHertzMindlin law{
        BondedHertzMindlin::Params::from(d.material, d.shear_friction, d.damping_beta(), d.bond_strength)};
    Simulation<BondedHertzMindlin> sim(*state_, law, SimulationConfig{dt, 0.05 * d.psd.min_diameter(), 1, true});
    CellServo servo = test::shear_servo(d, dt);
    const double axial_edge = sim.cell().edges().z;
    Shear out;
    try {
      while (-std::log(sim.cell().edges().z / axial_edge) < strain) {
        sim.step();
        sim.set_true_strain_rates(servo.update(sim.contact_stress(), sim.affine_stiffness(), dt));
        sim.take_breaks();
        ++out.steps;
        if (-std::log(sim.cell().edges().z / axial_edge) > 0.5 * strain)
          for (int k = 0; k < 2; ++k)
            out.lateral_error = std::max(
                out.lateral_error, std::abs(sim.contact_stress()[k] - d.confining_pressure) / d.confining_pressure);
      }
    } catch (const NumericalBlowUp& e) {
      out.blow_up = e.what();
      return out;
    }
    out.axial_stress = sim.contact_stress().z;
    sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3&, double overlap, const auto&) {
      out.overlap_ratio = std::max(out.overlap_ratio, overlap / (sim.radius(i) + sim.radius(j)));
    });
    return out;
  }

  static CaseDescription* description_;
  static State* state_;
};

CaseDescription* StiffestScene::description_ = nullptr;
State* StiffestScene::state_ = nullptr;

TEST_F(StiffestScene, FactorWellInsideTheBoundIsStableAndAccurate) {
  const double strain = 2e-3;
  const Shear reference = shear(0.1, strain);
  const Shear inside = shear(0.3, strain);
  ASSERT_FALSE(reference.blow_up) << *reference.blow_up;
  ASSERT_FALSE(inside.blow_up) << *inside.blow_up;
  EXPECT_GT(reference.axial_stress, description_->confining_pressure);  // it is being sheared
  EXPECT_NEAR(inside.axial_stress, reference.axial_stress, 0.01 * reference.axial_stress);
  EXPECT_LT(inside.lateral_error, 0.02);  // the servo holds σc
  // The scene is the stiffest of the range, and still far from the overlap bound.
  EXPECT_GT(inside.overlap_ratio, 0.01);
  EXPECT_LT(inside.overlap_ratio, 0.5 * BlowUpBounds{}.overlap_ratio);
}

TEST_F(StiffestScene, FactorWellBeyondTheBoundBlowsUpAndIsDetected) {
  const Shear beyond = shear(1.5, 2e-3);
  ASSERT_TRUE(beyond.blow_up) << "c = 1.5 ran " << beyond.steps << " steps without a blow-up";
  EXPECT_LT(beyond.steps, 2000);
  EXPECT_NE(beyond.blow_up->find("numerical blow-up at step"), std::string::npos) << *beyond.blow_up;
  EXPECT_NE(beyond.blow_up->find("beyond the bound"), std::string::npos) << *beyond.blow_up;
  EXPECT_NE(beyond.blow_up->find("time-step factor"), std::string::npos) << *beyond.blow_up;
}

TEST(TimeStepFactor, ProtocolRunBeyondTheBoundEndsWithTheDiagnostic) {
  // The runner lets NumericalBlowUp through with its message: the study runner records it as the
  // case's failure (orchestrator/scheduling/study_runner.cpp), `triax run` prints it.
  CaseDescription d = test::extreme_case(0.0, 10e6, 0.01);
  d.fidelity.time_step_factor = 4.0;
  try {
    run_triaxial_test(d, RunOptions{});
    ADD_FAILURE() << "c = 4 ran to the end";
  } catch (const NumericalBlowUp& e) {
    EXPECT_NE(std::string(e.what()).find("numerical blow-up at step"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace triax
