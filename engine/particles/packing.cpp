#include "engine/particles/packing.h"

#include <algorithm>
#include <numbers>

namespace triax {

double solid_volume(const Packing& packing) {
  double volume = 0.0;
  for (double r : packing.radii) volume += 4.0 / 3.0 * std::numbers::pi * r * r * r;
  return volume;
}

double min_radius(const Packing& packing) {
  return packing.radii.empty() ? 0.0 : *std::min_element(packing.radii.begin(), packing.radii.end());
}

double max_radius(const Packing& packing) {
  return packing.radii.empty() ? 0.0 : *std::max_element(packing.radii.begin(), packing.radii.end());
}

}  // namespace triax
