#pragma once
// A packing as files hold it: the cell and the spheres, in real coordinates.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/core/vec3.h"

namespace triax {

struct Packing {
  Vec3 cell_edges;               ///< Lx, Ly, Lz of the periodic cuboid from the origin, m
  std::vector<Vec3> positions;   ///< sphere centres, m (any image; wrapped on use)
  std::vector<double> radii;     ///< sphere radii, m
  std::vector<Vec3> velocities;  ///< optional, m/s (empty = at rest)
  /// Optional: the cell edges each sphere has crossed since its scene began, per axis (H5MD
  /// image; a scene's packing() fills it, files read leave it empty).
  std::vector<std::array<std::int32_t, 3>> images;

  [[nodiscard]] std::size_t size() const { return radii.size(); }
};

/// Total solid volume Σ (4/3)πR³, m³
double solid_volume(const Packing& packing);
/// Smallest and largest radius, m
double min_radius(const Packing& packing);
double max_radius(const Packing& packing);

}  // namespace triax
