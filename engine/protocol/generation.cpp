#include "engine/protocol/generation.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

#include "engine/neighbour/verlet_list.h"

namespace triax {

std::vector<Vec3> gas_velocities(const std::vector<double>& radii, const CaseDescription& description) {
  // Their own stream, so the positions are those of the gas at rest. Box–Muller on the same
  // portable conversion to [0, 1) as the positions.
  std::mt19937_64 rng(description.seed ^ 0x9e3779b97f4a7c15ULL);
  const auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  const auto gaussian = [&] {
    const double u = 1.0 - uniform();  // (0, 1]
    const double v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * std::numbers::pi * v);
  };
  std::vector<Vec3> velocities(radii.size());
  Vec3 momentum{};
  double mass = 0.0;  // in units of (4/3)πρ: the masses are proportional to R³
  for (std::size_t i = 0; i < radii.size(); ++i) {
    velocities[i] = Vec3{gaussian(), gaussian(), gaussian()} * description.gas_velocity;
    const double m = radii[i] * radii[i] * radii[i];
    momentum += velocities[i] * m;
    mass += m;
  }
  const Vec3 drift = momentum * (1.0 / mass);  // the gas as a whole stays at rest
  for (Vec3& v : velocities) v -= drift;
  return velocities;
}

Packing generate_gas(const CaseDescription& description) {
  const auto counts = description.psd.scaled_counts(description.fidelity.particle_count);
  const double edge = description.generation_cell_edge();
  Packing packing;
  packing.cell_edges = {edge, edge, edge};
  for (std::size_t k = 0; k < counts.size(); ++k)
    for (std::int64_t c = 0; c < counts[k]; ++c) packing.radii.push_back(0.5 * description.psd.classes[k].diameter);
  const std::size_t n = packing.radii.size();
  if (n == 0) throw std::invalid_argument("generation: no particles");
  if (2.0 * max_radius(packing) * 2.0 > edge)
    throw std::invalid_argument(
        fmt::format("generation: cell edge {:.4g} m is too small for spheres of diameter {:.4g} m", edge,
                    2.0 * max_radius(packing)));

  // A fixed, portable generator: std::mt19937_64's output is specified by the standard; the
  // conversion to [0, 1) is done here (not by a distribution) so every library gives the same bits.
  std::mt19937_64 rng(description.seed);
  const auto uniform = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<Vec3> scaled(n);
  for (std::size_t i = 0; i < n; ++i) scaled[i] = {uniform(), uniform(), uniform()};
  // Shuffle sizes so that file order is not size order.
  for (std::size_t i = n - 1; i > 0; --i) std::swap(packing.radii[i], packing.radii[rng() % (i + 1)]);

  // Push overlapping pairs apart (Jacobi sweeps: every pair's correction is computed from the
  // same positions, then all are applied), until no pair overlaps.
  const Vec3 edges = packing.cell_edges;
  const double min_r = min_radius(packing);
  // Pairs end at least this fraction of their radii sum apart, so no rounding of the positions
  // (e.g. through a file) can make them touch.
  constexpr double kClearance = 1e-9;
  VerletList list;
  for (int sweep = 0;; ++sweep) {
    if (sweep > 20000)
      throw std::runtime_error(
          fmt::format("generation: could not separate the spheres at solid fraction {} "
                      "(try a lower initial_solid_fraction)",
                      description.initial_solid_fraction));
    list.build(scaled, packing.radii, edges, 2.0 * kClearance * max_radius(packing));
    std::vector<Vec3> shift(n, Vec3{});
    double worst = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::uint32_t p = list.row_begin(i); p < list.row_begin(i + 1); ++p) {
        const std::uint32_t j = list.second(p);
        const ImageShift& s = list.shift(p);
        const Vec3 l = hadamard(
            Vec3{scaled[j].x - scaled[i].x + s.x, scaled[j].y - scaled[i].y + s.y, scaled[j].z - scaled[i].z + s.z},
            edges);
        const double distance = norm(l);
        const double overlap = (packing.radii[i] + packing.radii[j]) * (1.0 + kClearance) - distance;
        if (overlap <= 0.0) continue;
        worst = std::max(worst, overlap);
        const Vec3 normal = distance > 0.0 ? l * (1.0 / distance) : Vec3{1.0, 0.0, 0.0};
        // Each moves half the overlap plus a little, so the pair ends just apart.
        const Vec3 push = normal * (0.5 * overlap * 1.05 + 1e-12 * min_r);
        shift[i] -= push;
        shift[j] += push;
      }
    }
    if (worst <= 0.0) break;
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 s = scaled[i] + Vec3{shift[i].x / edges.x, shift[i].y / edges.y, shift[i].z / edges.z};
      for (int k = 0; k < 3; ++k) {
        s[k] -= std::floor(s[k]);
        if (s[k] >= 1.0) s[k] = 0.0;
      }
      scaled[i] = s;
    }
  }
  packing.positions.resize(n);
  for (std::size_t i = 0; i < n; ++i) packing.positions[i] = hadamard(scaled[i], edges);
  if (description.gas_velocity > 0.0) packing.velocities = gas_velocities(packing.radii, description);
  return packing;
}

}  // namespace triax
