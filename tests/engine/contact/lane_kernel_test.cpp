// Every contact law through the lane kernel (evaluate_lanes, what the force loop runs) on mixed
// batches, and pair by pair through the same kernel alone in a batch and through the scalar kernel
// (evaluate_pair, the law's evaluate<double>), on the same pairs — touching, separated, bonded in
// compression and in tension, breaking, sliding, unloading — with the same histories.
//  - A pair's force and updated history do not depend on the batch it is in, its lane, or a
//    partial batch: equal bit for bit to the pair evaluated alone.
//  - The scalar kernel takes every decision the lanes take (interaction, bond state, break) bit for
//    bit; its forces and histories agree to rounding: GCC contracts a·b + c into a fused
//    multiply-add in different places in the double and the SIMD instantiation (-ffp-contract=fast
//    is GCC's default), a last-bit difference that this test measured. The force loop only ever
//    runs the lanes, so a run's bits never depend on it.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/contact_lanes.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/material/material.h"

namespace triax {
namespace {

constexpr double kTimeStep = 1e-6;  // s
constexpr double kRadius = 1e-3;    // R*, m
constexpr double kMass = 1e-5;      // m*, kg

Material glass() {
  Material m;
  m.young_modulus = 7e10;
  m.poisson_ratio = 0.25;
  m.density = 2500.0;
  return m;
}

/// One pair of a scenario: what the loop would hand the law, and the history before the step.
template <class History>
struct Pair {
  std::string what;
  ContactKinematics contact;
  History history;
};

Vec3 unit(const Vec3& v) { return v * (1.0 / norm(v)); }

/// The kinematics of a pair at `overlap` (m) along a tilted normal, moving with `velocity` (m/s).
ContactKinematics kinematics(double overlap, const Vec3& velocity, int variant) {
  const Vec3 normal = unit(Vec3{1.0, 0.1 * variant, -0.05 * variant + 0.02});
  return {overlap, normal, velocity, kRadius * (1.0 + 0.01 * variant), kMass * (1.0 + 0.02 * variant)};
}

/// The lanes of pairs [p0, p0 + count) (count ≤ kLanes) run through evaluate_lanes; the forces of
/// the lanes that do not interact are zero, as the loop stores them.
template <class Law>
void run_lanes(const Law& law, const std::vector<Pair<typename Law::History>>& pairs, std::size_t p0, int count,
               typename Law::History* history, Vec3* force) {
  const auto lane = [&](auto field) {
    return LaneReal([&](auto k) { return field(pairs[p0 + std::min<std::size_t>(k, count - 1)].contact); });
  };
  ContactGeometry<LaneReal> contact;
  contact.overlap = lane([](const ContactKinematics& c) { return c.overlap; });
  contact.normal = {lane([](const ContactKinematics& c) { return c.normal.x; }),
                    lane([](const ContactKinematics& c) { return c.normal.y; }),
                    lane([](const ContactKinematics& c) { return c.normal.z; })};
  contact.relative_velocity = {lane([](const ContactKinematics& c) { return c.relative_velocity.x; }),
                               lane([](const ContactKinematics& c) { return c.relative_velocity.y; }),
                               lane([](const ContactKinematics& c) { return c.relative_velocity.z; })};
  contact.effective_radius = lane([](const ContactKinematics& c) { return c.effective_radius; });
  contact.effective_mass = lane([](const ContactKinematics& c) { return c.effective_mass; });
  const LaneMask valid = LaneReal([&](auto k) { return double(int(k) < count); }) > LaneReal(0.0);
  LaneContacts result;
  evaluate_lanes(law, contact, history, p0, count, valid, kTimeStep, result);
  for (int k = 0; k < count; ++k)
    force[p0 + k] = result.interacting[k]
                        ? Vec3{result.force.total.x[k], result.force.total.y[k], result.force.total.z[k]}
                        : Vec3{};
}

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

/// Agreement to rounding: a few units in the last place of the larger magnitude.
bool within_rounding(double a, double b) {
  return std::abs(a - b) <= 8.0 * std::numeric_limits<double>::epsilon() * std::max(std::abs(a), std::abs(b));
}

/// Runs the pairs through evaluate_lanes kLanes at a time, one by one through evaluate_lanes, and
/// one by one through evaluate_pair, and compares (see the top of this file).
template <class Law>
void expect_lanes_equal_scalar(const Law& law, const std::vector<Pair<typename Law::History>>& pairs) {
  using History = typename Law::History;
  std::vector<History> batched, alone, scalar;
  for (const auto& pair : pairs) {
    batched.push_back(pair.history);
    alone.push_back(pair.history);
    scalar.push_back(pair.history);
  }
  const std::size_t n = pairs.size();
  std::vector<Vec3> batched_force(n), alone_force(n), scalar_force(n);
  for (std::size_t p0 = 0; p0 < n; p0 += kLanes)
    run_lanes(law, pairs, p0, static_cast<int>(std::min<std::size_t>(kLanes, n - p0)), batched.data(),
              batched_force.data());
  for (std::size_t p = 0; p < n; ++p) {
    run_lanes(law, pairs, p, 1, alone.data(), alone_force.data());
    scalar_force[p] = evaluate_pair(law, pairs[p].contact, scalar[p], kTimeStep);
  }
  for (std::size_t p = 0; p < n; ++p) {
    const std::string where = pairs[p].what + " (pair " + std::to_string(p) + ")";
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(bits(batched_force[p][d]), bits(alone_force[p][d])) << where << ": force component " << d;
      EXPECT_EQ(bits(batched[p].tangential_force[d]), bits(alone[p].tangential_force[d]))
          << where << ": tangential force component " << d;
      EXPECT_TRUE(within_rounding(batched_force[p][d], scalar_force[p][d]))
          << where << ": force component " << d << ": lanes " << batched_force[p][d] << ", scalar "
          << scalar_force[p][d];
      EXPECT_TRUE(within_rounding(batched[p].tangential_force[d], scalar[p].tangential_force[d]))
          << where << ": tangential force component " << d;
      EXPECT_EQ(batched_force[p][d] == 0.0, scalar_force[p][d] == 0.0) << where << ": interaction";
    }
    EXPECT_EQ(bits(batched[p].tangential_stiffness), bits(alone[p].tangential_stiffness)) << where;
    EXPECT_TRUE(within_rounding(batched[p].tangential_stiffness, scalar[p].tangential_stiffness)) << where;
    if constexpr (Law::kHasBonds) {
      for (const History* other : {&alone[p], &scalar[p]}) {
        EXPECT_EQ(bits(batched[p].break_overlap), bits(other->break_overlap)) << where;
        EXPECT_EQ(batched[p].state, other->state) << where;
        EXPECT_EQ(batched[p].just_broke, other->just_broke) << where;
      }
    }
  }
}

/// The pairs of every scenario, repeated with variants so that they fill full batches and end in
/// a partial one. `history_of` gives each pair the history its scenario starts from.
template <class History, class HistoryOf>
std::vector<Pair<History>> scenarios(HistoryOf&& history_of) {
  const double touching = 2e-7, kt_now = 8e9 * std::sqrt(kRadius * touching);  // m, N/m (≈ 8 G* a)
  std::vector<Pair<History>> pairs;
  for (int variant = 0; variant < 3; ++variant) {
    const auto add = [&](std::string what, ContactKinematics c, History h) {
      pairs.push_back({what + " v" + std::to_string(variant), c, h});
    };
    add("touching, fresh", kinematics(touching, {1e-4, -2e-4, 3e-5}, variant), history_of("fresh", touching));
    add("approaching", kinematics(0.5 * touching, {-1e-3, 0.0, 1e-5}, variant), history_of("fresh", touching));
    add("separated with history", kinematics(-1e-8, {1e-3, 0.0, 0.0}, variant), history_of("loaded", touching));
    add("sliding", kinematics(touching, {0.0, 5.0, -3.0}, variant), history_of("loaded", touching));
    add("unloading (kt shrinks)", kinematics(0.25 * touching, {2e-4, 1e-4, 0.0}, variant),
        history_of("stiff", 4.0 * kt_now));
    add("bonded in compression", kinematics(touching, {1e-4, 2e-4, 0.0}, variant), history_of("bonded", touching));
    add("bonded in tension", kinematics(-2e-9, {1e-4, 0.0, 2e-4}, variant), history_of("bonded", touching));
    add("bonded, sliding", kinematics(-1e-9, {0.0, 8.0, 4.0}, variant), history_of("bonded", touching));
    add("breaking", kinematics(-1e-6, {1e-3, 0.0, 0.0}, variant), history_of("bonded", touching));
    add("broken, apart", kinematics(-1e-8, {0.0, 0.0, 1e-3}, variant), history_of("broken", touching));
  }
  pairs.pop_back();  // the last batch partial
  return pairs;
}

TEST(LaneKernel, HertzMindlinLanesEqualScalar) {
  const HertzMindlin law{HertzMindlin::Params::from(glass(), 0.3, 0.05)};
  using History = HertzMindlin::History;
  const auto pairs = scenarios<History>([](const std::string& kind, double scale) {
    if (kind == "fresh") return History{};
    // A tangential force partly out of the current contact plane (rotated into it by the law).
    if (kind == "stiff") return History{{0.0, 2e-3, 1e-3}, scale};
    return History{{1e-3, 4e-3, -2e-3}, 8e9 * std::sqrt(kRadius * scale)};
  });
  ASSERT_GT(pairs.size() % kLanes, 0u) << "the scenarios must end in a partial batch";
  expect_lanes_equal_scalar(law, pairs);
}

TEST(LaneKernel, BondedHertzMindlinLanesEqualScalar) {
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(glass(), 0.3, 0.05, 20.0)};
  using History = BondedHertzMindlin::History;
  const auto pairs = scenarios<History>([&](const std::string& kind, double scale) {
    History h{};
    if (kind == "fresh") return h;
    h.tangential_force = {1e-3, 4e-3, -2e-3};
    h.tangential_stiffness = kind == "stiff" ? scale : 8e9 * std::sqrt(kRadius * scale);
    if (kind == "bonded" || kind == "broken") {
      h.state = BondState::bonded;
      h.break_overlap = law.jkr(kRadius).break_overlap();
    }
    if (kind == "broken") {
      h.state = BondState::broken;
      h.break_overlap = 0.0;
    }
    return h;
  });
  // The scenarios must do what their names say: bonds break, and a bonded pair interacts apart.
  std::int64_t breaking = 0, bonded_apart = 0;
  for (const auto& pair : pairs) {
    if (pair.history.state != BondState::bonded) continue;
    breaking += pair.contact.overlap <= pair.history.break_overlap ? 1 : 0;
    bonded_apart += pair.contact.overlap < 0.0 && pair.contact.overlap > pair.history.break_overlap ? 1 : 0;
  }
  ASSERT_GT(breaking, 0);
  ASSERT_GT(bonded_apart, 0);
  expect_lanes_equal_scalar(law, pairs);
}

}  // namespace
}  // namespace triax
