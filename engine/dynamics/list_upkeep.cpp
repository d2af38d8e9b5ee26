#include "engine/dynamics/list_upkeep.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace triax {

double NeighbourUpkeep::largest_approach(double max_displacement2, const Vec3& edges, const Vec3& built,
                                         double distance) {
  double stretch_min = 1.0;
  for (int k = 0; k < 3; ++k) stretch_min = std::min(stretch_min, edges[k] / built[k]);
  return 2.0 * std::sqrt(max_displacement2) + (1.0 - stretch_min) * distance;
}

void NeighbourUpkeep::rebuild(const Vec3& edges, double max_radius, double reach, RangeSplitter& threads) {
  std::vector<Vec3>& scaled_positions = next_reference_;
  list_range_ = 2.0 * max_radius + reach;
  // Build into the spare list (reusing its buffers), then swap: the old list becomes the spare.
  if (candidate_skin_ > skin_) {
    if (!candidates_cover(scaled_positions, edges, max_radius, reach, threads)) {
      candidates_.build(scaled_positions, radii_, edges, candidate_skin_ + reach, threads);
      candidate_reference_ = scaled_positions;
      candidate_edges_ = edges;
      candidate_padding_ = candidate_skin_ + reach;
      ++candidate_build_count_;
    }
    spare_list_.build_from(candidates_, scaled_positions, radii_, edges, skin_ + reach, threads);
  } else {
    spare_list_.build(scaled_positions, radii_, edges, skin_ + reach, threads);
  }
  spare_list_.match(list_, history_source_, threads);
  std::swap(list_, spare_list_);
  std::swap(reference_position_, scaled_positions);
  reference_edges_ = edges;
  max_displacement2_ = 0.0;
  ++rebuild_count_;
}

bool NeighbourUpkeep::candidates_cover(const std::vector<Vec3>& scaled, const Vec3& edges, double max_radius,
                                       double reach, RangeSplitter& threads) const {
  // A pair the candidates lack was farther than Ri + Rj + padding when they were built; the bound
  // of needs_rebuild(), taken from the candidates' build, says how much closer it can have come.
  if (candidates_.particle_count() != scaled.size() || candidate_reference_.size() != scaled.size()) return false;
  const double max2 = threads.max_over(scaled.size(), 1024, [&](std::size_t i) {
    Vec3 d = scaled[i] - candidate_reference_[i];
    d -= Vec3{std::nearbyint(d.x), std::nearbyint(d.y), std::nearbyint(d.z)};  // across a wrap
    return norm2(hadamard(d, edges));
  });
  return largest_approach(max2, edges, candidate_edges_, 2.0 * max_radius + candidate_padding_) <
         candidate_padding_ - (skin_ + reach);
}

void NeighbourUpkeep::restore(const std::vector<std::uint32_t>& row_begin, const std::vector<std::uint32_t>& second,
                              const std::vector<ImageShift>& shift, const std::vector<Vec3>& reference_position,
                              const Vec3& reference_edges, double list_range, std::int64_t rebuild_count) {
  list_.assign(row_begin, second, shift);
  reference_position_ = reference_position;
  reference_edges_ = reference_edges;
  list_range_ = list_range;
  rebuild_count_ = rebuild_count;
  max_displacement2_ = 0.0;
  candidate_reference_.clear();  // candidates of the state replaced: the next rebuild searches the bins
}

}  // namespace triax
