#pragma once
// The pairs of a state that a viewer draws (docs/output-format.md, /connectivity): the intact
// cement bonds, and the contacts with the elastic forces they carry.
#include <array>
#include <cstdint>
#include <vector>

#include "engine/core/vec3.h"

namespace triax {

/// Two particles (indices in file order, as /particles/all/id) and the periodic image of the
/// second: with both positions wrapped into the cell [0, L), x_second + image ⊙ L − x_first is
/// the branch vector from the first to the second.
struct ParticlePair {
  std::int64_t first = 0, second = 0;
  std::array<std::int32_t, 3> image{};
};

struct ContactNetwork {
  std::vector<ParticlePair> bonds;     ///< every intact bond, touching or in tension (Observables::bonds_intact)
  std::vector<ParticlePair> contacts;  ///< every pair that carries a force (Observables::contacts)
  /// The elastic force of contacts[k] on its first particle (damping excluded, as in the
  /// stress), split into its normal and tangential parts, N; the second gets the opposite.
  std::vector<Vec3> normal_forces, tangential_forces;
};

}  // namespace triax
