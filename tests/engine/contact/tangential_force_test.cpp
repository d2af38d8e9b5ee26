// Thornton's loading/unloading rule for the Mindlin tangential force (docs/model.md#tangential-force), driven along
// a prescribed path and compared, step by step, with an implementation written here from the text.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

/// docs/model.md#tangential-force as written: rotate into the contact plane keeping |Ft|; loading (ΔFn ≥ 0)
/// Ft += kt Δδ; unloading Ft ← Ft kt/kt_prev + kt Δδ; cap |Ft| at μFn.
struct ThorntonReference {
  double effective_modulus;        // Pa
  double effective_shear_modulus;  // Pa
  double friction;
  Vec3 tangential_force;               // N
  double previous_normal_force = 0.0;  // N
  double previous_stiffness = 0.0;     // N/m
  bool unloaded = false;               // the last step took the unloading branch
  bool capped = false;                 // the last step hit the Coulomb cap

  /// Elastic force on the first sphere, N.
  Vec3 step(double overlap, double effective_radius, const Vec3& normal, const Vec3& relative_velocity, double dt) {
    const double normal_force = test::hertz_force(effective_modulus, effective_radius, overlap);
    const double stiffness = 8.0 * effective_shear_modulus * std::sqrt(effective_radius * overlap);
    const double magnitude = norm(tangential_force);
    if (magnitude > 0.0) {
      const Vec3 in_plane = tangential_force - normal * dot(tangential_force, normal);
      tangential_force = in_plane * (magnitude / norm(in_plane));
    }
    const Vec3 increment = (relative_velocity - normal * dot(relative_velocity, normal)) * dt;  // Δδ
    unloaded = normal_force - previous_normal_force < 0.0;
    if (unloaded) tangential_force = tangential_force * (stiffness / previous_stiffness);
    tangential_force += increment * stiffness;
    const double limit = friction * normal_force;
    capped = norm(tangential_force) >= limit;
    if (capped) tangential_force = tangential_force * (limit / norm(tangential_force));
    previous_normal_force = normal_force;
    previous_stiffness = stiffness;
    return tangential_force - normal * normal_force;
  }
};

struct PathStep {
  double overlap;          // m
  double tilt;             // rotation of the normal about y, rad
  Vec3 relative_velocity;  // m/s
};

// Load normally, shear, partially unload, reload while shearing and tilting, then slide.
std::vector<PathStep> thornton_path() {
  std::vector<PathStep> path;
  const double full = 1e-7;                                                      // m
  for (int k = 1; k <= 10; ++k) path.push_back({full * k / 10.0, 0.0, Vec3{}});  // normal loading
  // Tangential loading; the normal component of the velocity must not count.
  for (int k = 0; k < 5; ++k) path.push_back({full, 0.0, Vec3{2e-6, 0.0, 5e-6}});
  for (int k = 1; k <= 5; ++k) path.push_back({full * (1.0 - 0.08 * k), 0.0, Vec3{2e-7, 0.0, 0.0}});  // unload to 0.6
  double tilt = 0.0;
  for (int k = 1; k <= 6; ++k) {  // reload to 1.2, turning the contact plane
    tilt += 0.01;
    path.push_back({full * (0.6 + 0.1 * k), tilt, Vec3{1e-6, 1e-6, 0.0}});
  }
  for (int k = 0; k < 20; ++k) {  // slide
    tilt += 0.005;
    path.push_back({1.2 * full, tilt, Vec3{1e-5, 2e-6, 0.0}});
  }
  for (int k = 1; k <= 5; ++k)
    path.push_back({1.2 * full * (1.0 - 0.05 * k), tilt, Vec3{1e-5, 0.0, 0.0}});  // slide while unloading
  return path;
}

TEST(ThorntonTangential, FollowsModelAlongLoadUnloadReloadSlidePath) {
  const Material material;
  const double friction = 0.3, dt = 1e-3, effective_radius = 5e-5, effective_mass = 1e3;
  const HertzMindlin law{HertzMindlin::Params::from(material, friction, 0.0)};
  ThorntonReference reference{test::effective_modulus_of(70e9, 0.3), test::effective_shear_modulus_of(70e9, 0.3),
                              friction, Vec3{}};
  HertzMindlin::History history{};
  int unloading_steps = 0, sliding_steps = 0, tangential_steps = 0;
  int k = 0;
  for (const PathStep& s : thornton_path()) {
    const Vec3 normal{std::sin(s.tilt), 0.0, std::cos(s.tilt)};
    const ContactKinematics contact{s.overlap, normal, s.relative_velocity, effective_radius, effective_mass};
    const Vec3 force = law.force_on_first(contact, history, dt);
    const Vec3 expected = reference.step(s.overlap, effective_radius, normal, s.relative_velocity, dt);
    const double scale = friction * reference.previous_normal_force;  // natural size of Ft, N
    EXPECT_LE(norm(force - expected), 1e-12 * norm(expected)) << "step " << k;
    EXPECT_LE(norm(history.tangential_force - reference.tangential_force), 1e-12 * scale) << "step " << k;
    if (norm(reference.tangential_force) > 0.0) {
      ++tangential_steps;
      if (reference.unloaded) ++unloading_steps;
    }
    if (reference.capped) {
      ++sliding_steps;
      EXPECT_NEAR(norm(history.tangential_force) / (friction * reference.previous_normal_force), 1.0, 1e-14)
          << "step " << k;
    } else {
      EXPECT_LT(norm(history.tangential_force), friction * reference.previous_normal_force) << "step " << k;
    }
    ++k;
  }
  // The path must exercise every branch of the rule, or the comparison proves little.
  EXPECT_GE(unloading_steps, 5);
  EXPECT_GE(sliding_steps, 15);
  EXPECT_GE(tangential_steps, 40);
}

// Thornton's scaling matters: without it the force after partial unloading is visibly different.
TEST(ThorntonTangential, UnloadingScalesStoredForceByStiffnessRatio) {
  const Material material;
  const double dt = 1e-3, effective_radius = 5e-5;
  const HertzMindlin law{HertzMindlin::Params::from(material, 10.0, 0.0)};
  const Vec3 normal{0.0, 0.0, 1.0};
  HertzMindlin::History history{};
  (void)law.force_on_first({1e-7, normal, Vec3{3e-6, 0.0, 0.0}, effective_radius, 1e3}, history, dt);
  const Vec3 before = history.tangential_force;
  (void)law.force_on_first({0.5e-7, normal, Vec3{}, effective_radius, 1e3}, history, dt);
  // kt ∝ a ∝ sqrt(α): halving α scales Ft by 1/sqrt(2).
  EXPECT_LE(norm(history.tangential_force - before * std::sqrt(0.5)), 1e-14 * norm(before));
  // Reloading does not scale back.
  (void)law.force_on_first({1e-7, normal, Vec3{}, effective_radius, 1e3}, history, dt);
  EXPECT_LE(norm(history.tangential_force - before * std::sqrt(0.5)), 1e-14 * norm(before));
}

}  // namespace
}  // namespace triax
