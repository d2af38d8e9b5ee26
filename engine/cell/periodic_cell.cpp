#include "engine/cell/periodic_cell.h"

#include <cmath>

#include <fmt/format.h>

namespace triax {

PeriodicCell::PeriodicCell(Vec3 edges) : edges_(edges) {
  for (int k = 0; k < 3; ++k) {
    if (!(edges_[k] > 0.0) || !std::isfinite(edges_[k])) {
      throw std::invalid_argument(
          fmt::format("cell edge {} is {} m; it must be a positive length", "xyz"[k], edges_[k]));
    }
  }
}

void PeriodicCell::advance(double dt) {
  for (int k = 0; k < 3; ++k) edges_[k] *= std::exp(-true_strain_rates_[k] * dt);
}

void PeriodicCell::require_thickness(double interaction_range) const {
  for (int k = 0; k < 3; ++k) {
    if (edges_[k] < 2.0 * interaction_range) {
      throw CellTooThin(
          fmt::format("periodic cell too thin: edge {} is {:.6g} m but must be at least {:.6g} m (twice the "
                      "interaction range: largest diameter plus neighbour skin); use more particles or a "
                      "smaller skin",
                      "xyz"[k], edges_[k], 2.0 * interaction_range));
    }
  }
}

}  // namespace triax
