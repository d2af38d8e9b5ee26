#pragma once
// One SIMD batch of the pair loop: kLanes consecutive pairs of the list gather their particles'
// records, the loop forms each contact's geometry (periodic image, affine relative velocity), the
// law evaluates it (engine/contact/contact_lanes.h), and the batch adds its stress and stiffness
// to the block's sums and writes its pair forces. Branch-free: pairs that do not interact are
// computed and masked out, so every pair goes through the same instructions whatever the split
// between threads.
#include <array>
#include <cstddef>
#include <cstdint>

#include "engine/contact/contact_kinematics.h"
#include "engine/contact/contact_lanes.h"
#include "engine/core/lane_records.h"
#include "engine/core/lanes.h"
#include "engine/core/vec3.h"
#include "engine/dynamics/particle_records.h"
#include "engine/dynamics/rotation.h"

namespace triax {

/// The arrays and constants of one step's pair loop. Per-pair arrays are padded to whole batches
/// with copies of the last pair (read, never written).
template <class History>
struct PairLoopInputs {
  const PositionRadius* pos;
  const VelocityMass* vel;
  const std::uint32_t* first;      ///< padded
  const std::uint32_t* second;     ///< padded
  const double* shift[3];          ///< image shift per axis, padded
  const double* effective_radius;  ///< padded
  const double* effective_mass;    ///< padded
  const double* sum_radii;         ///< Ri + Rj, padded
  History* history;
  Vec3* pair_force;
  /// Rotation::free only (null otherwise): the spheres' angular state, and per pair the torque
  /// on its first particle (slot 2p) and on its second (slot 2p + 1), N·m.
  const SpinInertia* spin;
  Vec3* pair_torque;
  Vec3 edges;                  ///< cell edges, m
  Vec3 rate;                   ///< D of the last step, 1/s
  double dt;                   ///< s
  double overlap_ratio_bound;  ///< BlowUpBounds::overlap_ratio
};

/// Per-lane running sums of a block (reduced across lanes once, at the block's end): diagonal of
/// Σ f ⊗ l (N·m) and of Σ kn (n ⊗ l)² (N·m, the affine stiffness times V).
struct LaneSums {
  LaneReal stress[3] = {LaneReal(0.0), LaneReal(0.0), LaneReal(0.0)};
  LaneReal stiffness[3] = {LaneReal(0.0), LaneReal(0.0), LaneReal(0.0)};
  std::int64_t breaks = 0;                          ///< bonds broken in the block
  LaneMask beyond_overlap_bound = LaneMask(false);  ///< α > bound·(Ri+Rj), or α not finite
};

/// The batch of pairs [p0, p0 + count). Flattened: the SIMD library's small functions must all be
/// inlined to stay in registers. With Rotation::free the relative velocity is that of the contact
/// point and the batch writes the torques of its forces (docs/model.md#rotation); with
/// Rotation::locked neither is compiled.
template <Rotation R, class Law>
[[gnu::flatten]] inline void evaluate_batch(std::size_t p0, int count, const Law& law,
                                            const PairLoopInputs<typename Law::History>& in, LaneSums& sums) {
  const double* pos = reinterpret_cast<const double*>(in.pos);
  const double* vel = reinterpret_cast<const double*>(in.vel);
  const std::uint32_t* first = in.first + p0;
  const std::uint32_t* second = in.second + p0;
  const auto contiguous = [&](const double* v) { return LaneReal(v + p0, stdx::element_aligned); };
  // One 32-byte record load per particle and lane, transposed in registers (lane_records.h).
  const std::array<LaneReal, 4> at_i = gather_records4(pos, first), at_j = gather_records4(pos, second);
  const Vec3Of<LaneReal> branch{(at_j[0] - at_i[0] + contiguous(in.shift[0])) * LaneReal(in.edges.x),
                                (at_j[1] - at_i[1] + contiguous(in.shift[1])) * LaneReal(in.edges.y),
                                (at_j[2] - at_i[2] + contiguous(in.shift[2])) * LaneReal(in.edges.z)};
  const LaneReal sum_radii = contiguous(in.sum_radii);
  const LaneReal distance = square_root(dot(branch, branch));
  ContactGeometry<LaneReal> contact;
  contact.overlap = sum_radii - distance;
  // Blow-up watch: written !(α ≤ bound) so that a NaN overlap is caught too. Padding lanes copy
  // the last pair, so they never flag a pair that does not.
  sums.beyond_overlap_bound =
      sums.beyond_overlap_bound || !(contact.overlap <= LaneReal(in.overlap_ratio_bound) * sum_radii);
  contact.normal = branch * (LaneReal(1.0) / distance);
  const std::array<LaneReal, 4> velocity_i = gather_records4(vel, first), velocity_j = gather_records4(vel, second);
  // D·l is rounded before it is added (no FMA): the contraction the kernel's results were fixed with.
  contact.relative_velocity = {velocity_j[0] - velocity_i[0] + rounded_product(LaneReal(in.rate.x), branch.x),
                               velocity_j[1] - velocity_i[1] + rounded_product(LaneReal(in.rate.y), branch.y),
                               velocity_j[2] - velocity_i[2] + rounded_product(LaneReal(in.rate.z), branch.z)};
  // docs/model.md#rotation: the contact point lies at Ri − α/2 from i's centre along n and at
  // Rj − α/2 from j's along −n, so the spins add −(arm_i ωi + arm_j ωj) × n to the velocity of j's
  // surface relative to i's there.
  [[maybe_unused]] LaneReal arm_i, arm_j;
  if constexpr (R == Rotation::free) {
    const double* spin = reinterpret_cast<const double*>(in.spin);
    const LaneReal half_overlap = LaneReal(0.5) * contact.overlap;
    arm_i = at_i[3] - half_overlap;
    arm_j = at_j[3] - half_overlap;
    const Vec3Of<LaneReal> spins{gather_records(spin, first, 0) * arm_i + gather_records(spin, second, 0) * arm_j,
                                 gather_records(spin, first, 1) * arm_i + gather_records(spin, second, 1) * arm_j,
                                 gather_records(spin, first, 2) * arm_i + gather_records(spin, second, 2) * arm_j};
    contact.relative_velocity = contact.relative_velocity - cross(spins, contact.normal);
  }
  contact.effective_radius = contiguous(in.effective_radius);
  contact.effective_mass = contiguous(in.effective_mass);
  const LaneMask valid = LaneReal([&](auto k) { return double(int(k) < count); }) > LaneReal(0.0);
  LaneContacts result;
  evaluate_lanes(law, contact, in.history, p0, count, valid, in.dt, result);
  sums.breaks += result.breaks;

  const LaneMask& touching = result.interacting;
  const LaneReal zero(0.0);
  const Vec3Of<LaneReal>& normal = contact.normal;
  // −(elastic force on i)
  const Vec3Of<LaneReal> elastic_on_j = normal * result.force.normal_force - result.tangential_force;
  const LaneReal axial[3] = {normal.x * branch.x, normal.y * branch.y, normal.z * branch.z};
  sums.stress[0] += select(touching, elastic_on_j.x * branch.x, zero);
  sums.stress[1] += select(touching, elastic_on_j.y * branch.y, zero);
  sums.stress[2] += select(touching, elastic_on_j.z * branch.z, zero);
  for (int d = 0; d < 3; ++d)
    sums.stiffness[d] += select(touching, result.force.normal_stiffness * axial[d] * axial[d], zero);
  const LaneReal fx = select(touching, result.force.total.x, zero), fy = select(touching, result.force.total.y, zero);
  const LaneReal fz = select(touching, result.force.total.z, zero);
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "pair forces are 3 contiguous doubles");
  double* forces = reinterpret_cast<double*>(in.pair_force + p0);
  if (!store_records3(forces, count, fx, fy, fz)) store_strided<3>(forces, 3, count, {fx, fy, fz});
  if constexpr (R == Rotation::free) {
    // The force F on i acts at the contact point: torque arm_i n × F on i, and (−arm_j n) × (−F)
    // = arm_j n × F on j. The arms sum to |l|, so the pair adds no angular momentum.
    const Vec3Of<LaneReal> moment = cross(normal, Vec3Of<LaneReal>{fx, fy, fz});
    double* torques = reinterpret_cast<double*>(in.pair_torque + 2 * p0);
    store_strided<6>(
        torques, 6, count,
        {moment.x * arm_i, moment.y * arm_i, moment.z * arm_i, moment.x * arm_j, moment.y * arm_j, moment.z * arm_j});
  }
}

}  // namespace triax
