// The Hertz–Mindlin law on its own (docs/model.md#hertz-normal-force to #damping): closed forms for the normal force,
// the damping terms, the contact-plane rotation of the stored tangential force, and separation.
#include "engine/contact/hertz_mindlin.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double kRadius1 = 1e-4;    // m
constexpr double kRadius2 = 7.5e-5;  // m

double reference_effective_radius() { return 1.0 / (1.0 / kRadius1 + 1.0 / kRadius2); }

TEST(HertzMindlin, NormalForceMatchesHertz) {
  const Material m;
  const HertzMindlin law{HertzMindlin::Params::from(m, 0.3, 0.0)};
  const double rstar = reference_effective_radius();
  const double estar = test::effective_modulus_of(70e9, 0.3);
  for (double overlap : {1e-12, 1e-10, 1e-8, 1e-6, 1e-5}) {
    const double expected = 4.0 / 3.0 * estar * std::sqrt(rstar) * std::pow(overlap, 1.5);  // eq. hertz-force
    EXPECT_NEAR(law.normal_force(overlap, effective_radius(kRadius1, kRadius2)) / expected, 1.0, 1e-12);
  }
  EXPECT_EQ(law.normal_force(0.0, rstar), 0.0);
  EXPECT_EQ(law.normal_force(-1e-9, rstar), 0.0);
}

TEST(HertzMindlin, EffectiveModuliFollowModelDefinitions) {
  Material m;
  m.young_modulus = 3.1e9;
  m.poisson_ratio = 0.21;
  EXPECT_NEAR(m.effective_modulus() / test::effective_modulus_of(3.1e9, 0.21), 1.0, 1e-14);
  EXPECT_NEAR(m.effective_shear_modulus() / test::effective_shear_modulus_of(3.1e9, 0.21), 1.0, 1e-14);
  EXPECT_NEAR(effective_radius(kRadius1, kRadius2) / reference_effective_radius(), 1.0, 1e-15);
}

// At rest and without history, force_on_first is the repulsive Hertz force along −n.
TEST(HertzMindlin, StaticContactPushesFirstAlongMinusNormal) {
  const Material m;
  const HertzMindlin law{HertzMindlin::Params::from(m, 0.3, 0.0159)};
  const Vec3 normal = Vec3{1.0, -2.0, 0.5} * (1.0 / std::sqrt(5.25));
  const double overlap = 3e-7;
  ContactKinematics contact{overlap, normal, Vec3{}, reference_effective_radius(), 1e3};
  HertzMindlin::History history{};
  const Vec3 force = law.force_on_first(contact, history, 1e-3);
  const double fn = test::hertz_force(test::effective_modulus_of(70e9, 0.3), reference_effective_radius(), overlap);
  EXPECT_LE(norm(force + normal * fn), 1e-12 * fn);
  EXPECT_EQ(history.tangential_force, Vec3{});
}

// docs/model.md#damping: Fnd = 2β sqrt(m* kn) vn, Ftd = 2β sqrt(m* kt) vt, and damping stays out of the
// stored Ft. First step of a new contact: Ft = kt vt Δt.
TEST(HertzMindlin, DampingTermsMatchClosedFormAndStayOutOfHistory) {
  const Material m;
  const double damping = 0.2, dt = 1e-3;
  const HertzMindlin law{HertzMindlin::Params::from(m, 10.0, damping)};  // μ large: no sliding
  const double rstar = reference_effective_radius(), mstar = 2.5e3, overlap = 2e-7;
  const Vec3 normal{0.0, 0.0, 1.0};
  const double normal_speed = 3e-6;  // separating, m/s
  const Vec3 tangential_velocity{2e-6, -1e-6, 0.0};
  ContactKinematics contact{overlap, normal, tangential_velocity + normal * normal_speed, rstar, mstar};
  HertzMindlin::History history{};
  const Vec3 force = law.force_on_first(contact, history, dt);

  const double estar = test::effective_modulus_of(70e9, 0.3);
  const double gstar = test::effective_shear_modulus_of(70e9, 0.3);
  const double fn = test::hertz_force(estar, rstar, overlap);
  const double kn = test::hertz_stiffness(estar, rstar, overlap);
  const double kt = 8.0 * gstar * std::sqrt(rstar * overlap);
  const Vec3 stored = tangential_velocity * (kt * dt);
  const Vec3 expected = normal * (2.0 * damping * std::sqrt(mstar * kn) * normal_speed - fn) + stored +
                        tangential_velocity * (2.0 * damping * std::sqrt(mstar * kt));
  EXPECT_LE(norm(force - expected), 1e-12 * norm(expected));
  EXPECT_LE(norm(history.tangential_force - stored), 1e-12 * norm(stored));
  EXPECT_NEAR(history.tangential_stiffness / kt, 1.0, 1e-12);
}

// docs/model.md#tangential-force and #damping: when sliding, the stored Ft sits at μFn exactly; the damping force comes
// on top.
TEST(HertzMindlin, SlidingCapIgnoresDamping) {
  const Material m;
  const double damping = 0.1, friction = 0.3, dt = 1e-3;
  const HertzMindlin law{HertzMindlin::Params::from(m, friction, damping)};
  const double rstar = reference_effective_radius(), mstar = 2.5e3, overlap = 2e-7;
  const Vec3 normal{0.0, 1.0, 0.0};
  const Vec3 tangential_velocity{1e-2, 0.0, 0.0};  // far past the slip displacement in one step
  ContactKinematics contact{overlap, normal, tangential_velocity, rstar, mstar};
  HertzMindlin::History history{};
  const Vec3 force = law.force_on_first(contact, history, dt);

  const double estar = test::effective_modulus_of(70e9, 0.3);
  const double gstar = test::effective_shear_modulus_of(70e9, 0.3);
  const double fn = test::hertz_force(estar, rstar, overlap);
  const double kt = 8.0 * gstar * std::sqrt(rstar * overlap);
  EXPECT_NEAR(norm(history.tangential_force) / (friction * fn), 1.0, 1e-14);
  EXPECT_LE(std::abs(dot(history.tangential_force, normal)), 1e-15 * fn);
  const Vec3 expected =
      normal * (-fn) + Vec3{friction * fn, 0.0, 0.0} + tangential_velocity * (2.0 * damping * std::sqrt(mstar * kt));
  EXPECT_LE(norm(force - expected), 1e-12 * norm(expected));
}

// docs/model.md#tangential-force: before the update the stored Ft is brought into the current contact plane
// (normal component removed) with its magnitude kept.
TEST(HertzMindlin, StoredTangentialForceIsRotatedIntoNewPlaneKeepingMagnitude) {
  const Material m;
  const HertzMindlin law{HertzMindlin::Params::from(m, 10.0, 0.0)};
  const double rstar = reference_effective_radius(), overlap = 2e-7;
  const double kt = 8.0 * test::effective_shear_modulus_of(70e9, 0.3) * std::sqrt(rstar * overlap);
  for (double tilt : {1e-6, 0.05, 0.3, 1.2}) {
    const Vec3 stored{1.3e-3, -0.4e-3, 0.0};  // in the plane of n = z
    HertzMindlin::History history{stored, kt};
    const Vec3 normal{std::sin(tilt) * 0.6, std::sin(tilt) * 0.8, std::cos(tilt)};
    ContactKinematics contact{overlap, normal, Vec3{}, rstar, 1e3};
    (void)law.force_on_first(contact, history, 1e-3);
    const Vec3 in_plane = stored - normal * dot(stored, normal);
    const Vec3 expected = in_plane * (norm(stored) / norm(in_plane));
    const Vec3& rotated = history.tangential_force;
    EXPECT_NEAR(norm(rotated) / norm(stored), 1.0, 1e-14) << "tilt " << tilt;
    EXPECT_LE(std::abs(dot(rotated, normal)), 1e-15 * norm(stored)) << "tilt " << tilt;
    EXPECT_LE(norm(rotated - expected), 1e-14 * norm(stored)) << "tilt " << tilt;
  }
}

TEST(HertzMindlin, SeparationForgetsHistory) {
  HertzMindlin::History history{Vec3{1e-3, 2e-3, 0.0}, 5e4};
  EXPECT_FALSE(HertzMindlin::interacts(0.0, history));
  EXPECT_FALSE(HertzMindlin::interacts(-1e-12, history));
  EXPECT_TRUE(HertzMindlin::interacts(1e-15, history));
  EXPECT_EQ(HertzMindlin::reach(history), 0.0);
  HertzMindlin::separate(history);
  EXPECT_EQ(history.tangential_force, Vec3{});
  EXPECT_EQ(history.tangential_stiffness, 0.0);
}

}  // namespace
}  // namespace triax
