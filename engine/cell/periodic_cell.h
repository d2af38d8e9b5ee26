#pragma once
// Cuboid periodic cell deformed homogeneously by principal true strain rates (docs/model.md#periodic-cell-and-stress).
#include <stdexcept>
#include <string>

#include "engine/core/vec3.h"

namespace triax {

/// Thrown when a cell edge is too short for the interaction range (a sphere would see two images
/// of another sphere).
class CellTooThin : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class PeriodicCell {
 public:
  /// `edges`: Lx, Ly, Lz, m (the cell spans [0, L) on each axis)
  explicit PeriodicCell(Vec3 edges);

  [[nodiscard]] const Vec3& edges() const { return edges_; }
  [[nodiscard]] double volume() const { return edges_.x * edges_.y * edges_.z; }

  /// True strain rates ε̇_k = −L̇_k/L_k, compression positive, 1/s
  void set_true_strain_rates(const Vec3& rates) { true_strain_rates_ = rates; }
  [[nodiscard]] const Vec3& true_strain_rates() const { return true_strain_rates_; }
  /// D = diag(L̇x/Lx, L̇y/Ly, L̇z/Lz) = −ε̇, 1/s
  [[nodiscard]] Vec3 deformation_rate() const { return -true_strain_rates_; }

  /// L_k ← L_k exp(−ε̇_k dt): exact for constant true strain rates over the step.
  void advance(double dt);

  /// Throws CellTooThin unless every edge is at least twice `interaction_range` (m).
  void require_thickness(double interaction_range) const;

 private:
  Vec3 edges_;
  Vec3 true_strain_rates_;
};

}  // namespace triax
