#include <gtest/gtest.h>
#include <cstdio>
#define collide collide_scratch
#define CollisionResult CollisionResultScratch
#define restitution_by_rk4 rk4_scratch
#define kinetic_energy ke_scratch
#define PairCollision PairCollisionScratch
#define DampedCollision DampedCollisionScratch
#define ModelAndStrong ModelAndStrongScratch
#include "tests/engine/dynamics/pair_collision_test.cpp"
namespace triax { namespace {
TEST(Scratch, Collision) {
  for (double dt : {4e-3, 2e-3, 1e-3, 1e-4, 5e-5}) {
    auto r = collide_scratch(0.0, dt);
    double b = ke_scratch(r.mass1, r.velocity1_before, r.mass2, r.velocity2_before);
    double a = ke_scratch(r.mass1, r.velocity1_after, r.mass2, r.velocity2_after);
    std::printf("dt %g steps %ld dE %.3e\n", dt, (long)r.contact_steps, a/b-1);
  }
  for (double beta : {0.0159154943, 0.2}) for (double dt : {1e-3, 1e-4}) {
    auto r = collide_scratch(beta, dt);
    double ap = r.velocity1_before - r.velocity2_before;
    double e = (r.velocity2_after - r.velocity1_after)/ap;
    double ref = rk4_scratch(beta, ap, 200000), ref2 = rk4_scratch(beta, ap, 50000);
    std::printf("beta %g dt %g e %.10f ref %.10f diff %.3e refconv %.3e\n", beta, dt, e, ref, e-ref, ref-ref2);
  }
}
}}
