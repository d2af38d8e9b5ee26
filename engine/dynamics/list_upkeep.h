#pragma once
// Neighbour-list upkeep (docs/engine.md, neighbour search): when the list must be rebuilt, and the
// rebuild itself, from a candidate list with a wider skin that is searched from the bins only when
// it may miss a pair. The list, pairs, images and order are the same with candidates as without,
// so the choice never changes a bit of a run. The scene carries its pairs' histories across a
// rebuild with history_source().
#include <cstdint>
#include <vector>

#include "engine/core/parallel_ranges.h"
#include "engine/core/vec3.h"
#include "engine/neighbour/verlet_list.h"

namespace triax {

class NeighbourUpkeep {
 public:
  /// `skin`: the list's skin (m); `candidate_skin`: the candidates' (m; ≤ skin searches the bins
  /// at every rebuild).
  NeighbourUpkeep(double skin, double candidate_skin) : skin_(skin), candidate_skin_(candidate_skin) {}

  [[nodiscard]] const VerletList& list() const { return list_; }

  /// How much closer two particles can have come since a list was built at cell edges `built`:
  /// 2 max|δ| (fluctuating motion) plus (1 − λmin)·`distance`, λ = L/L_built per axis, for a
  /// pair `distance` (m) apart then. `max_displacement2` is max |L ⊙ (s − s_built)|², m².
  [[nodiscard]] static double largest_approach(double max_displacement2, const Vec3& edges, const Vec3& built,
                                               double distance);

  /// max |L ⊙ (s − s_ref)|² over the particles since the last rebuild, m² (the loop measures it
  /// while it integrates).
  void set_max_displacement2(double max_displacement2) { max_displacement2_ = max_displacement2; }
  /// A pair outside the list at the last build was farther than Ri + Rj + reach + skin: the list
  /// stays complete while it cannot have come closer by the skin, at cell edges `edges` (m).
  [[nodiscard]] bool needs_rebuild(const Vec3& edges) const {
    return largest_approach(max_displacement2_, edges, reference_edges_, list_range_ + skin_) >= skin_;
  }

  /// Buffers the scene fills before rebuild(): wrapped scaled positions and radii (m), kept to
  /// reuse their memory. The positions become the reference of the new list.
  [[nodiscard]] std::vector<Vec3>& next_positions() { return next_reference_; }
  [[nodiscard]] std::vector<double>& next_radii() { return radii_; }
  /// Builds the list of the next_positions() at cell edges `edges` (m), with interaction range
  /// 2 `max_radius` + `reach` (m) plus the skin, on `threads`, and makes them the reference.
  void rebuild(const Vec3& edges, double max_radius, double reach, RangeSplitter& threads);
  /// Per pair of the list built by the last rebuild(): its index in the list before, or −1.
  [[nodiscard]] const std::vector<std::int64_t>& history_source() const { return history_source_; }

  /// Scaled positions and cell edges (m) at the last rebuild.
  [[nodiscard]] const std::vector<Vec3>& reference_positions() const { return reference_position_; }
  [[nodiscard]] const Vec3& reference_edges() const { return reference_edges_; }
  /// 2 R_max + bond reach of the last rebuild, m
  [[nodiscard]] double list_range() const { return list_range_; }
  [[nodiscard]] std::int64_t rebuild_count() const { return rebuild_count_; }
  /// Searches of the bins for the candidate list since construction (not checkpointed).
  [[nodiscard]] std::int64_t candidate_build_count() const { return candidate_build_count_; }

  /// Takes a saved list and its reference (a checkpoint, another law's scene); the next rebuild
  /// searches the bins.
  void restore(const std::vector<std::uint32_t>& row_begin, const std::vector<std::uint32_t>& second,
               const std::vector<ImageShift>& shift, const std::vector<Vec3>& reference_position,
               const Vec3& reference_edges, double list_range, std::int64_t rebuild_count);

 private:
  /// Whether the candidate list holds every pair within Ri + Rj + skin + reach of `scaled`.
  [[nodiscard]] bool candidates_cover(const std::vector<Vec3>& scaled, const Vec3& edges, double max_radius,
                                      double reach, RangeSplitter& threads) const;

  double skin_;
  double candidate_skin_;
  VerletList list_;
  VerletList spare_list_;
  VerletList candidates_;                  ///< superset of the list, with candidate_skin
  std::vector<Vec3> candidate_reference_;  ///< wrapped scaled positions at its build
  Vec3 candidate_edges_;                   ///< m
  double candidate_padding_ = 0.0;         ///< candidate_skin + reach of its build, m
  std::vector<Vec3> reference_position_;
  Vec3 reference_edges_;
  double list_range_ = 0.0;
  double max_displacement2_ = 0.0;
  std::int64_t rebuild_count_ = 0;
  std::int64_t candidate_build_count_ = 0;
  // rebuild buffers, kept to reuse their memory
  std::vector<Vec3> next_reference_;
  std::vector<double> radii_;
  std::vector<std::int64_t> history_source_;
};

}  // namespace triax
