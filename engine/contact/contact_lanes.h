#pragma once
// A contact law on a batch of consecutive pairs of the list, and its scalar twin on one pair: the
// two ways the force loop (and the lane-against-scalar test) runs a law. The law owns its history
// layout and its lane loads and stores; these functions only sequence them, so that the loop never
// sees a law's fields.
#include <cstddef>
#include <cstdint>

#include "engine/contact/contact_kinematics.h"
#include "engine/core/lanes.h"

namespace triax {

/// What one batch of pairs gives the loop.
struct LaneContacts {
  ContactForce<LaneReal> force;       ///< per lane, meaningful where `interacting`
  Vec3Of<LaneReal> tangential_force;  ///< elastic Ft on i after the update, N, meaningful where `interacting`
  LaneMask interacting;               ///< the valid lanes whose pair interacts at this step
  std::int64_t breaks = 0;            ///< bonds that broke in this batch (their histories are marked)
};

/// Runs `law` on pairs p0 + k (k < count ≤ kLanes; `valid` holds the lanes k < count) of
/// geometry `contact`: loads their histories, evaluates every lane branch-free, stores the
/// histories back (separated where a pair no longer interacts) and marks the bonds pulled past
/// their break. `time_step` in s. Fills `out` in place (the batch's registers are never copied
/// as one aggregate).
template <class Law>
[[gnu::always_inline]] inline void evaluate_lanes(const Law& law, const ContactGeometry<LaneReal>& contact,
                                                  typename Law::History* history, std::size_t p0, int count,
                                                  const LaneMask& valid, double time_step, LaneContacts& out) {
  using State = typename Law::template PairState<LaneReal>;
  State state = Law::load_lanes(history, p0, count);
  out.interacting = valid && contact.overlap > Law::interaction_threshold(state);
  if constexpr (Law::kHasBonds) {
    const State loaded = state;
    const LaneMask broke = valid && Law::breaking_lanes(state, contact.overlap);
    out.force = law.template evaluate<LaneReal>(contact, state, time_step);
    out.tangential_force = Law::tangential_force(state);
    Law::store_lanes(history, p0, count, state, out.interacting);
    if (any_lane(broke)) out.breaks = Law::mark_broken_lanes(history, p0, broke, loaded);
  } else {
    out.force = law.template evaluate<LaneReal>(contact, state, time_step);
    out.tangential_force = Law::tangential_force(state);
    Law::store_lanes(history, p0, count, state, out.interacting);
  }
}

/// The same step for one pair, as the scalar reference of evaluate_lanes: the total force on i
/// (N) of a pair that interacts, else zero with the pair separated (a bond breaks).
template <class Law>
Vec3 evaluate_pair(const Law& law, const ContactKinematics& contact, typename Law::History& history, double time_step) {
  if (!Law::interacts(contact.overlap, history)) {
    Law::separate(history);
    return Vec3{};
  }
  return law.force_on_first(contact, history, time_step);
}

}  // namespace triax
