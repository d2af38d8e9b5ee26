#pragma once
// What configures a scene and what a scene is: SimulationConfig (time step, skins, threads) and
// SimulationState, everything needed to continue with identical bits (saved in checkpoints, and
// the bridge between laws at the bonding event).
#include <array>
#include <cstdint>
#include <vector>

#include "engine/core/vec3.h"
#include "engine/neighbour/verlet_list.h"

namespace triax {

/// The candidate skin the runner and `triax bench` use, over the list's skin: the bins are
/// searched at about every third rebuild instead of every one (docs/performance.md).
inline constexpr double kCandidateSkinRatio = 4.0;

struct SimulationConfig {
  double time_step = 0.0;    ///< Δt, s
  double skin = 0.0;         ///< Verlet skin added to the interaction range, m
  int threads = 1;           ///< threads of this scene (≥ 1): its ThreadTeam
  bool spatial_sort = true;  ///< reorder particles by cell-list bin at start (cache locality)
  /// Skin of the candidate list the neighbour list is rebuilt from, m; the bins are searched
  /// only when the candidates no longer cover every pair (docs/performance.md). A value ≤ skin
  /// searches the bins at every rebuild. The results do not depend on it.
  double candidate_skin = 0.0;
};

/// Everything a scene needs to continue with identical bits: saved in checkpoints, and the
/// bridge between laws at the bonding event. Particles in the simulation's (spatial) order.
template <class History>
struct SimulationState {
  Vec3 cell_edges;             ///< m
  Vec3 true_strain_rates;      ///< 1/s, compression positive
  Vec3 last_deformation_rate;  ///< D of the last step, 1/s
  Vec3 reference_edges;        ///< cell edges at the last neighbour rebuild, m
  std::int64_t step_count = 0;
  /// The clock: the simulated time is time_origin + (step_count − time_origin_step) clock_time_step,
  /// so that a scene whose Δt changed (the shear's own, docs/model.md#time-step) keeps its time,
  /// and a scene continued at another Δt than the state's starts from the state's time. s, steps;
  /// clock_time_step 0: the Δt the scene is continued at (a state saved before Δt could change).
  double time_origin = 0.0;
  std::int64_t time_origin_step = 0;
  double clock_time_step = 0.0;
  std::int64_t rebuild_count = 0;
  std::int64_t broken_bonds = 0;
  double list_range = 0.0;            ///< 2 R_max + bond reach of the last rebuild, m
  std::vector<Vec3> scaled_position;  ///< cell units (not wrapped since the last rebuild)
  /// Cell edges each particle has crossed since the scene began (H5MD image, at the last rebuild):
  /// its unwrapped position is (scaled_position + image) · edges. Empty: none crossed.
  std::vector<std::array<std::int32_t, 3>> image;
  std::vector<double> radius;  ///< m
  std::vector<double> mass;    ///< kg
  std::vector<Vec3> velocity;  ///< fluctuating, m/s
  /// ω, rad/s, of a scene whose rotations are free; empty for one whose rotations are locked.
  std::vector<Vec3> angular_velocity;
  std::vector<Vec3> force;  ///< net force of the last step, N
  std::vector<std::uint32_t> original_index;
  std::vector<Vec3> reference_position;  ///< scaled positions at the last rebuild
  std::vector<std::uint32_t> row_begin;  ///< neighbour list rows
  std::vector<std::uint32_t> second;
  std::vector<ImageShift> shift;
  std::vector<History> history;  ///< per listed pair
};

}  // namespace triax
