// The modified JKR bond (docs/model.md#cement-bond) against references evaluated here, independently of the
// code under test: eqs. jkr-overlap to jkr-failure-overlap in SI, the paper's α/αf(Fn/Fnc) relation, a bisection root
// of jkr-overlap.
#include "engine/contact/jkr_bond.h"
#include "engine/contact/bonded_hertz_mindlin.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

constexpr double pi = std::numbers::pi;

/// The reference pair (tests/engine/scenes.h) and the engine objects built from its values.
struct Reference : test::JkrReference {
  static Reference of(double radius1, double radius2, double bond_strength) {
    return {test::JkrReference::of(radius1, radius2, bond_strength)};
  }
  JkrBond relations() const { return JkrBond(E(), R(), gamma()); }
  BondedHertzMindlin law(double friction = 0.3, double damping = 0.0) const {
    return BondedHertzMindlin{{effective_modulus, effective_shear_modulus, friction, damping, bond_strength}};
  }
};

/// The paper's relation (docs/model.md#cement-bond): α/αf as a function of f = Fn/Fnc, stable branch.
double paper_scaled_overlap(double f) {
  const double root = std::sqrt(1.0 + f);
  return (3.0 * f + 2.0 + 2.0 * root) / (std::pow(3.0, 2.0 / 3.0) * std::cbrt(f + 2.0 + 2.0 * root));
}

/// One step of the force loop for one pair (engine/dynamics/simulation.h): separate when the pair
/// does not interact, force_on_first otherwise. Normal along x, tangential motion along y.
template <class Law>
Vec3 loop_step(const Law& law, typename Law::History& history, double overlap, double effective_radius,
               Vec3 relative_velocity = {}, double effective_mass = 1e-3) {
  if (!Law::interacts(overlap, history)) {
    Law::separate(history);
    return Vec3{};
  }
  ContactKinematics contact{overlap, {1.0, 0.0, 0.0}, relative_velocity, effective_radius, effective_mass};
  return law.force_on_first(contact, history, 1.0);
}

double relative_gap(double value, double reference, double scale) { return std::abs(value - reference) / scale; }

// The reference pair of the issue: radii 0.1 mm and 0.075 mm, Γ = 20 J/m².
const Reference reference_pair = Reference::of(1e-4, 7.5e-5, 20.0);

TEST(JkrBond, LandmarksOfModelSection34) {
  const Reference& ref = reference_pair;
  const JkrBond bond = ref.relations();
  const double fnc = ref.critical_force();
  EXPECT_LT(relative_gap(bond.critical_force(), fnc, fnc), 1e-14);
  EXPECT_LT(relative_gap(bond.failure_overlap(), ref.failure_overlap(), ref.failure_overlap()), 1e-14);
  EXPECT_LT(relative_gap(bond.break_overlap(), ref.break_overlap(), ref.failure_overlap()), 1e-14);
  EXPECT_LT(relative_gap(bond.critical_contact_radius(), ref.critical_contact_radius(), ref.critical_contact_radius()),
            1e-14);
  // α = 0: Fn = −(8/9) Fnc, a³ = 2π Γ R*²/E* (eq. jkr-overlap with α = 0).
  EXPECT_LT(relative_gap(bond.normal_force(0.0), -8.0 / 9.0 * fnc, fnc), 1e-14);
  const double zero_load_radius = std::cbrt(2.0 * pi * ref.gamma() * ref.R() * ref.R() / ref.E());
  EXPECT_LT(relative_gap(bond.contact_radius(0.0), zero_load_radius, zero_load_radius), 1e-14);
  // Maximum tension −Fnc at α = −αf/3^(2/3), and nothing more tensile anywhere on the branch.
  EXPECT_LT(relative_gap(bond.normal_force(ref.break_overlap()), -fnc, fnc), 1e-14);
  for (int k = 0; k <= 2000; ++k) {
    const double overlap = ref.break_overlap() * (1.0 - k / 1000.0);  // break → −break
    EXPECT_GE(bond.normal_force(overlap), -fnc * (1.0 + 1e-14)) << overlap;
  }
  // Plain JKR would hold to α = −αf with Fn = −(5/9) Fnc: on the branch the modified bond never
  // reaches (a³ = R* Fnc/(12 E*), where dα/da = 0, below a_c).
  const double plain_end_radius = std::cbrt(ref.R() * fnc / (12.0 * ref.E()));
  EXPECT_LT(relative_gap(ref.overlap(plain_end_radius), -ref.failure_overlap(), ref.failure_overlap()), 1e-12);
  EXPECT_LT(relative_gap(ref.force(plain_end_radius), -5.0 / 9.0 * fnc, fnc), 1e-12);
  EXPECT_LT(plain_end_radius, bond.critical_contact_radius());
}

TEST(JkrBond, PaperRelationMatchesTheContactRadiusForm) {
  for (const Reference& ref :
       {reference_pair, Reference::of(1.775e-4, 1.775e-4, 40.0), Reference::of(7.5e-5, 7.5e-5, 1.0)}) {
    const double fnc = ref.critical_force();
    const double af = ref.failure_overlap();
    const JkrBond bond = ref.relations();
    for (int k = 0; k <= 600; ++k) {
      const double f = -1.0 + std::pow(k / 600.0, 3.0) * 200.0;  // Fn/Fnc from −1 to 199, dense near −1
      // a from eq. jkr-force: a quadratic q u² − l u − f Fnc = 0 in u = a^(3/2), larger root (the stable
      // branch). With eq. jkr-critical-force the discriminant l² + 4 q f Fnc is l² (1 + f): no cancellation at f = −1.
      const double quadratic = 4.0 * ref.E() / (3.0 * ref.R());
      const double linear = std::sqrt(8.0 * pi * ref.gamma() * ref.E());
      const double u = linear * (1.0 + std::sqrt(1.0 + f)) / (2.0 * quadratic);
      const double a = std::cbrt(u * u);
      const double overlap = ref.overlap(a);
      EXPECT_LT(relative_gap(overlap / af, paper_scaled_overlap(f), std::max(1.0, std::abs(overlap / af))), 1e-12) << f;
      EXPECT_LT(relative_gap(bond.normal_force(overlap), f * fnc, std::max(std::abs(f), 1.0) * fnc), 1e-12) << f;
    }
  }
}

TEST(JkrBond, AccurateFiniteMonotoneAndContinuousAtTheExtremes) {
  // Γ over nine decades; radii from the smallest to the largest of the PSD and 100× beyond both ways.
  const std::vector<double> strengths = {1e-6, 1e-3, 1.0, 20.0, 1e3};
  const std::vector<double> radii = {7.5e-7, 7.5e-5, 1.775e-4, 1.775e-2};
  for (double gamma : strengths) {
    for (std::size_t i = 0; i < radii.size(); ++i) {
      for (std::size_t j = i; j < radii.size(); ++j) {
        const Reference ref = Reference::of(radii[i], radii[j], gamma);
        const JkrBond bond = ref.relations();
        const double fnc = ref.critical_force();
        EXPECT_LT(relative_gap(bond.break_overlap(), ref.break_overlap(), ref.failure_overlap()), 1e-13);
        // The stable branch: from the break to zero, then 1e-15 m to 10% of the smaller radius.
        std::vector<double> overlaps;
        for (int k = 0; k < 100; ++k) overlaps.push_back(ref.break_overlap() * (1.0 - k / 100.0));
        const double largest = 0.1 * std::min(radii[i], radii[j]);
        for (double overlap = 1e-15; overlap < largest; overlap *= 1.25) overlaps.push_back(overlap);
        overlaps.push_back(largest);
        double previous_force = -2.0 * fnc, previous_overlap = ref.break_overlap() * 2.0;
        for (double overlap : overlaps) {
          const JkrBond::State state = bond.at_overlap(overlap);
          const double reference_radius = ref.contact_radius(overlap);
          const double reference_force = ref.force(reference_radius);
          const std::string where = ::testing::PrintToString(std::vector<double>{gamma, radii[i], radii[j], overlap});
          ASSERT_TRUE(std::isfinite(state.normal_force) && std::isfinite(state.contact_radius)) << where;
          EXPECT_LT(relative_gap(state.normal_force, reference_force, std::max(std::abs(reference_force), fnc)), 1e-12)
              << where;
          EXPECT_LT(relative_gap(state.contact_radius, reference_radius, reference_radius), 1e-12) << where;
          if (previous_overlap >= ref.break_overlap()) {
            EXPECT_GT(state.normal_force, previous_force) << where;  // Fn increasing in α on the stable branch
            // Continuity: dFn/dα ≤ 2 E* a on the branch (equality in the Hertz limit).
            EXPECT_LE(state.normal_force - previous_force,
                      2.0 * ref.E() * reference_radius * (overlap - previous_overlap) * (1.0 + 1e-9) + 1e-12 * fnc)
                << where;
          }
          previous_force = state.normal_force;
          previous_overlap = overlap;
        }
      }
    }
  }
}

/// a ≥ a_c with α(a) = `alpha` (eq. jkr-overlap), by bisection in long double (64-bit significand), and Fn(a) (eq.
/// jkr-force) there: a reference ~2000× finer than a double, independent of the force loop's form in sqrt(a).
struct LongDoubleRoot {
  long double contact_radius, normal_force;
};
LongDoubleRoot long_double_root(const test::JkrReference& ref, double alpha) {
  const long double pi_l = 3.141592653589793238462643383279502884L;
  const long double e = ref.E(), r = ref.R(), g = ref.gamma();
  auto overlap = [&](long double a) { return a * a / r - std::sqrt(2.0L * pi_l * g * a / e); };
  const long double critical = std::cbrt(3.0L * r * (1.5L * pi_l * g * r) / (4.0L * e));
  long double lo = critical, hi = 2.0L * critical + 2.0L * std::sqrt(r * std::abs(static_cast<long double>(alpha)));
  while (overlap(hi) < alpha) hi *= 2.0L;
  for (int k = 0; k < 20000; ++k) {
    const long double mid = 0.5L * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (overlap(mid) < alpha ? lo : hi) = mid;
  }
  const long double a = 0.5L * (lo + hi);
  return {a, 4.0L * e * a * a * a / (3.0L * r) - std::sqrt(8.0L * pi_l * g * e * a * a * a)};
}

// The force loop's root (jkr_stable_root through JkrNormal, as a bond stores α_break) to rounding over the whole
// stable branch: from the break point to 10% of the radius, for Γ over nine decades and radii over four.
TEST(JkrNormal, RootToRoundingOverTheWholeStableBranch) {
  double worst_radius = 0.0, worst_force = 0.0;
  for (double gamma : {1e-6, 1e-3, 1.0, 20.0, 1e3}) {
    for (double radius : {7.5e-7, 7.5e-5, 1.775e-4, 1.775e-2}) {
      const Reference ref = Reference::of(radius, 0.75 * radius, gamma);
      const double break_overlap = ref.law().jkr(ref.R()).break_overlap();  // as bond() stores it
      const JkrNormal slot(ref.E(), ref.gamma());
      std::vector<double> overlaps;
      for (int k = 0; k <= 400; ++k) overlaps.push_back(break_overlap * (1.0 - std::pow(k / 400.0, 2.0)));
      for (double overlap = 1e-16; overlap < 0.1 * radius; overlap *= 1.1) overlaps.push_back(overlap);
      for (double overlap : overlaps) {
        const JkrNormal::Contact<double> state = slot.at<double>(overlap, ref.R(), break_overlap);
        const LongDoubleRoot reference = long_double_root(ref, overlap);
        const std::string where = ::testing::PrintToString(std::vector<double>{gamma, radius, overlap});
        const double radius_error =
            static_cast<double>(std::abs(state.contact_radius - reference.contact_radius) / reference.contact_radius);
        const double force_error = static_cast<double>(
            std::abs(state.normal_force - reference.normal_force) /
            std::max(std::abs(reference.normal_force), static_cast<long double>(ref.critical_force())));
        EXPECT_LT(radius_error, 1e-15) << where;
        EXPECT_LT(force_error, 2e-15) << where;
        EXPECT_EQ(state.critical_force, ref.critical_force()) << where;
        worst_radius = std::max(worst_radius, radius_error);
        worst_force = std::max(worst_force, force_error);
      }
    }
  }
  RecordProperty("worst_relative_error_contact_radius", ::testing::PrintToString(worst_radius));
  RecordProperty("worst_relative_error_normal_force", ::testing::PrintToString(worst_force));
}

TEST(BondedHertzMindlin, BreaksJustBeyondTheMaximumTensionNeverBefore) {
  const Reference& ref = reference_pair;
  const BondedHertzMindlin law = ref.law();
  BondedHertzMindlin::History history{};
  ASSERT_TRUE(law.bond(history, 1e-8, ref.R()));
  EXPECT_EQ(history.state, BondState::bonded);
  EXPECT_LT(relative_gap(BondedHertzMindlin::reach(history), -ref.break_overlap(), ref.failure_overlap()), 1e-14);
  const double fnc = ref.critical_force();
  // Pull apart in fine steps to just inside the maximum-tension point: still bonded, Fn → −Fnc.
  for (int k = 0; k <= 1000; ++k) {
    const double overlap = 1e-8 + (ref.break_overlap() * (1.0 - 1e-9) - 1e-8) * (k / 1000.0);
    const Vec3 force = loop_step(law, history, overlap, ref.R());
    ASSERT_EQ(history.state, BondState::bonded) << overlap;
    EXPECT_LT(relative_gap(-force.x, ref.force_at_overlap(overlap), fnc), 1e-12) << overlap;
  }
  EXPECT_LT(relative_gap(law.normal_force(ref.break_overlap() * (1.0 - 1e-9), ref.R(), history), -fnc, fnc), 1e-12);
  EXPECT_FALSE(history.just_broke);
  // Just beyond: broken, the break flagged for the loop, no force, no reach.
  const Vec3 force = loop_step(law, history, ref.break_overlap() * (1.0 + 1e-9), ref.R());
  EXPECT_EQ(force, Vec3{});
  EXPECT_EQ(history.state, BondState::broken);
  EXPECT_TRUE(history.just_broke);
  EXPECT_EQ(BondedHertzMindlin::reach(history), 0.0);
  BondedHertzMindlin::clear_break(history);
  EXPECT_FALSE(history.just_broke);
  // Back inside the old bond range while apart: a broken pair does not interact (no re-bonding).
  EXPECT_FALSE(BondedHertzMindlin::interacts(ref.break_overlap() * 0.5, history));
  EXPECT_FALSE(law.bond(history, 1e-8, ref.R()));
  EXPECT_EQ(history.state, BondState::broken);
}

TEST(BondedHertzMindlin, ForceOnFirstBreaksWhenCalledBeyondTheBreak) {
  // The loop never calls force_on_first on a pair that does not interact, but if a caller does, the
  // bond breaks there too, with the same bookkeeping.
  const Reference& ref = reference_pair;
  const BondedHertzMindlin law = ref.law();
  BondedHertzMindlin::History history{};
  ASSERT_TRUE(law.bond(history, 1e-9, ref.R()));
  ContactKinematics contact{ref.break_overlap() * 1.01, {1.0, 0.0, 0.0}, {}, ref.R(), 1e-3};
  EXPECT_EQ(law.force_on_first(contact, history, 1.0), Vec3{});
  EXPECT_EQ(history.state, BondState::broken);
  EXPECT_TRUE(history.just_broke);
}

TEST(BondedHertzMindlin, LoadingUnloadingAndReloadingFollowOneCurve) {
  const Reference& ref = reference_pair;
  const BondedHertzMindlin law = ref.law();
  BondedHertzMindlin::History history{};
  ASSERT_TRUE(law.bond(history, 1e-9, ref.R()));
  const double peak = 5e-8, tensile = ref.break_overlap() * 0.99;
  const int points = 400;
  std::vector<double> grid;  // tensile → peak; walked both ways, so the overlaps are the same bits
  for (int k = 0; k <= points; ++k) grid.push_back(tensile + (peak - tensile) * k / points);
  auto walk = [&](bool upwards) {
    std::vector<double> forces(grid.size());
    for (int n = 0; n <= points; ++n) {
      const int k = upwards ? n : points - n;
      forces[k] = -loop_step(law, history, grid[k], ref.R()).x;
      EXPECT_EQ(history.state, BondState::bonded);
    }
    return forces;
  };
  (void)loop_step(law, history, 1e-9, ref.R());
  const std::vector<double> loading = walk(true);     // into compression (from tensile)
  const std::vector<double> unloading = walk(false);  // into tension
  const std::vector<double> reloading = walk(true);   // back into compression
  for (int k = 0; k <= points; ++k) {
    EXPECT_EQ(unloading[k], loading[k]) << k;
    EXPECT_EQ(reloading[k], unloading[k]) << k;
    EXPECT_LT(relative_gap(reloading[k], ref.force_at_overlap(grid[k]),
                           std::max(std::abs(reloading[k]), ref.critical_force())),
              1e-12);
    if (k > 0) {
      EXPECT_GT(loading[k], loading[k - 1]);
    }
  }
}

TEST(BondedHertzMindlin, HertzStateIsHertzMindlinBitForBit) {
  const Reference& ref = reference_pair;
  const BondedHertzMindlin bonded_law = ref.law(0.3, 0.0159);
  const HertzMindlin hertz_law{{ref.effective_modulus, ref.effective_shear_modulus, 0.3, 0.0159}};
  BondedHertzMindlin::History bonded_history{};
  HertzMindlin::History hertz_history{};
  std::uint64_t seed = 12345;
  auto uniform = [&seed] {  // a fixed LCG: reproducible without <random>'s implementation freedom
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(seed >> 11) * 0x1.0p-53;
  };
  for (int k = 0; k < 3000; ++k) {
    const double overlap = 4e-8 * std::sin(k * 0.01) + 1e-8 * (uniform() - 0.5);  // touching and apart
    const Vec3 velocity{1e-9 * (uniform() - 0.5), 3e-9 * (uniform() - 0.5), 1e-9 * (uniform() - 0.5)};
    const Vec3 bonded_force = loop_step(bonded_law, bonded_history, overlap, ref.R(), velocity);
    const Vec3 hertz_force = loop_step(hertz_law, hertz_history, overlap, ref.R(), velocity);
    ASSERT_EQ(bonded_force, hertz_force) << k;
    ASSERT_EQ(bonded_history.tangential_force, hertz_history.tangential_force) << k;
    ASSERT_EQ(bonded_history.tangential_stiffness, hertz_history.tangential_stiffness) << k;
    ASSERT_EQ(bonded_law.elastic_force(overlap, ref.R(), bonded_history).normal,
              hertz_law.elastic_force(overlap, ref.R(), hertz_history).normal);
    ASSERT_EQ(bonded_history.state, BondState::hertz);
  }
}

TEST(BondedHertzMindlin, BrokenPairPushedBackTogetherIsPlainHertz) {
  const Reference& ref = reference_pair;
  const BondedHertzMindlin bonded_law = ref.law(0.3, 0.0159);
  const HertzMindlin hertz_law{{ref.effective_modulus, ref.effective_shear_modulus, 0.3, 0.0159}};
  BondedHertzMindlin::History history{};
  ASSERT_TRUE(bonded_law.bond(history, 2e-8, ref.R()));
  (void)loop_step(bonded_law, history, 2e-8, ref.R(), {0.0, 1e-9, 0.0});     // some tangential history
  (void)loop_step(bonded_law, history, 2.0 * ref.break_overlap(), ref.R());  // pulled apart: breaks
  ASSERT_EQ(history.state, BondState::broken);
  ASSERT_TRUE(history.just_broke);
  EXPECT_NE(history.tangential_force, Vec3{});  // the Ft at the break, for the loop to record
  BondedHertzMindlin::clear_break(history);
  HertzMindlin::History hertz_history{};  // a new Hertz contact
  for (int k = 0; k < 500; ++k) {
    const double overlap = 3e-8 * std::sin(k * 0.02) - 5e-9;
    const Vec3 velocity{0.0, 2e-10 * std::cos(k * 0.05), 1e-10};
    const Vec3 broken_force = loop_step(bonded_law, history, overlap, ref.R(), velocity);
    const Vec3 hertz_force = loop_step(hertz_law, hertz_history, overlap, ref.R(), velocity);
    ASSERT_EQ(broken_force, hertz_force) << k;
    ASSERT_EQ(history.tangential_force, hertz_history.tangential_force) << k;
    ASSERT_EQ(history.state, BondState::broken);
    ASSERT_EQ(BondedHertzMindlin::reach(history), 0.0);
    EXPECT_LT(relative_gap(bonded_law.elastic_force(overlap, ref.R(), history).normal, ref.hertz_force(overlap),
                           ref.critical_force()),
              1e-14);
  }
}

TEST(BondedHertzMindlin, CoulombCapOfABondIsMuTimesFnPlusTwoFnc) {
  const Reference& ref = reference_pair;
  const double friction = 0.3;
  const BondedHertzMindlin law = ref.law(friction);
  const double fnc = ref.critical_force();
  for (double overlap : {0.0, ref.break_overlap() * 0.9, 3e-8}) {
    BondedHertzMindlin::History history{};
    ASSERT_TRUE(law.bond(history, 1e-9, ref.R()));
    const double a = ref.contact_radius(overlap);
    const double cap = friction * (ref.force(a) + 2.0 * fnc);
    // A small tangential displacement sticks: Ft = 8 G* a δ (Mindlin, JKR contact radius).
    const double small = 0.01 * cap / (8.0 * ref.effective_shear_modulus * a);
    Vec3 force = loop_step(law, history, overlap, ref.R(), {0.0, small, 0.0});
    EXPECT_LT(relative_gap(history.tangential_force.y, 8.0 * ref.effective_shear_modulus * a * small, 0.01 * cap),
              1e-12);
    EXPECT_LT(relative_gap(force.y, history.tangential_force.y, cap), 1e-15);
    // Keep sliding the same way: the force saturates at μ (Fn + 2 Fnc), even in tension.
    for (int k = 0; k < 300; ++k) force = loop_step(law, history, overlap, ref.R(), {0.0, small, 0.0});
    EXPECT_LT(relative_gap(history.tangential_force.y, cap, cap), 1e-12) << overlap;
    EXPECT_EQ(history.state, BondState::bonded);
  }
}

// The paper's cap (eq. 5): |Ft| ≤ μ Fn with Fn the JKR force, so a bonded pair in tension carries
// no tangential force and a compressed one slides at μ Fn.
TEST(BondedHertzMindlin, PaperCapIsMuTimesTheJkrForceAndZeroInTension) {
  const Reference& ref = reference_pair;
  const double friction = 0.3;
  const BondedHertzMindlin law{{ref.effective_modulus, ref.effective_shear_modulus, friction, 0.0, ref.bond_strength,
                                BondedSlidingLimit::paper}};
  const double fnc = ref.critical_force();
  for (double overlap : {0.0, ref.break_overlap() * 0.9, 3e-8}) {
    BondedHertzMindlin::History history{};
    ASSERT_TRUE(law.bond(history, 1e-9, ref.R()));
    const double a = ref.contact_radius(overlap);
    const double fn = ref.force(a);
    const double cap = friction * std::max(fn, 0.0);
    const double step = 1e-2 * (cap + friction * fnc) / (8.0 * ref.effective_shear_modulus * a);
    for (int k = 0; k < 300; ++k) (void)loop_step(law, history, overlap, ref.R(), {0.0, step, 0.0});
    EXPECT_LE(std::abs(history.tangential_force.y - cap), 1e-12 * friction * fnc) << overlap;
    EXPECT_EQ(history.state, BondState::bonded);
  }
}

TEST(BondedHertzMindlin, DampingUsesTheJkrContactRadius) {
  const Reference& ref = reference_pair;
  const double beta = 0.0159, mass = 2e-3, speed = 1e-7;
  const BondedHertzMindlin law = ref.law(0.3, beta);
  BondedHertzMindlin::History history{};
  ASSERT_TRUE(law.bond(history, 1e-9, ref.R()));
  const double overlap = 1e-8;
  const Vec3 force = loop_step(law, history, overlap, ref.R(), {speed, 0.0, 0.0}, mass);
  const double a = ref.contact_radius(overlap);
  // docs/model.md#damping: Fnd = 2β sqrt(m* kn) vn, kn = 2 E* a; force on i along −n for a repulsive Fn.
  const double expected = 2.0 * beta * std::sqrt(mass * 2.0 * ref.E() * a) * speed - ref.force(a);
  EXPECT_LT(relative_gap(force.x, expected, std::abs(expected)), 1e-12);
  // The elastic force (stress tensor) excludes damping.
  EXPECT_LT(relative_gap(law.elastic_force(overlap, ref.R(), history).normal, ref.force(a), std::abs(ref.force(a))),
            1e-12);
}

TEST(BondedHertzMindlin, StatesReachAndSeparation) {
  const Reference& ref = reference_pair;
  BondedHertzMindlin::History history{};
  EXPECT_EQ(history.state, BondState::hertz);
  EXPECT_EQ(BondedHertzMindlin::reach(history), 0.0);
  EXPECT_FALSE(BondedHertzMindlin::interacts(0.0, history));
  // No bond when apart or when Γ = 0.
  EXPECT_FALSE(ref.law().bond(history, 0.0, ref.R()));
  EXPECT_FALSE(Reference::of(1e-4, 7.5e-5, 0.0).law().bond(history, 1e-8, ref.R()));
  EXPECT_EQ(history.state, BondState::hertz);
  // A Hertz pair that stops touching forgets its tangential history.
  (void)loop_step(ref.law(), history, 1e-8, ref.R(), {0.0, 1e-9, 0.0});
  ASSERT_NE(history.tangential_force, Vec3{});
  (void)loop_step(ref.law(), history, -1e-10, ref.R());
  EXPECT_EQ(history.tangential_force, Vec3{});
  EXPECT_EQ(history.tangential_stiffness, 0.0);
  EXPECT_EQ(history.state, BondState::hertz);
  // Bonding keeps the tangential history; a bonded pair interacts while apart, up to the break.
  (void)loop_step(ref.law(), history, 1e-8, ref.R(), {0.0, 1e-9, 0.0});
  const Vec3 tangential = history.tangential_force;
  ASSERT_TRUE(ref.law().bond(history, 1e-8, ref.R()));
  EXPECT_EQ(history.tangential_force, tangential);
  EXPECT_FALSE(ref.law().bond(history, 1e-8, ref.R()));  // once
  EXPECT_TRUE(BondedHertzMindlin::interacts(0.5 * ref.break_overlap(), history));
  EXPECT_FALSE(BondedHertzMindlin::interacts(ref.break_overlap() * (1.0 + 1e-12), history));
  // The bond's reach covers exactly its interaction range (the loop's distance test).
  EXPECT_EQ(BondedHertzMindlin::reach(history), -history.break_overlap);
}

}  // namespace
}  // namespace triax
