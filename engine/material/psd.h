#pragma once
// Particle size distribution by counts (docs/model.md#particles-and-material), scalable to any particle count.
#include <cstdint>
#include <vector>

namespace triax {

struct SizeClass {
  double diameter;     ///< m
  std::int64_t count;  ///< spheres of this diameter in the reference sample
};

struct ParticleSizeDistribution {
  std::vector<SizeClass> classes;

  /// The reference PSD of docs/model.md#particles-and-material: 5206 spheres, 0.15–0.355 mm.
  static ParticleSizeDistribution reference();

  [[nodiscard]] std::int64_t total_count() const;
  /// Counts for `particles` spheres keeping the proportions (largest-remainder rounding; every
  /// class keeps at least one sphere when particles ≥ the number of classes).
  [[nodiscard]] std::vector<std::int64_t> scaled_counts(std::int64_t particles) const;
  [[nodiscard]] double min_diameter() const;
  [[nodiscard]] double max_diameter() const;
  /// Mean diameter by count, m
  [[nodiscard]] double mean_diameter() const;
  /// Σ (π/6) d³ over the reference counts, m³
  [[nodiscard]] double solid_volume() const;
};

}  // namespace triax
