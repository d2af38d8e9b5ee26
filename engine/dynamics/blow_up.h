#pragma once
// When a step is a numerical blow-up rather than physics (docs/stability.md): the bounds the loop
// checks at no cost, the exception it throws, and the cold diagnostics that find the pair or the
// particle to name once a check has fired.
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>

#include "engine/dynamics/particle_records.h"
#include "engine/neighbour/verlet_list.h"

namespace triax {

/// Bounds past which a state is a numerical blow-up rather than physics (docs/stability.md, with
/// the values stable runs reach: far below both).
struct BlowUpBounds {
  /// Largest α/(Ri+Rj) of an interacting pair. Hertz and JKR are small-strain contact mechanics
  /// (a ≪ R); at 0.1 two equal spheres overlap by a fifth of their radius, a ≈ 0.63 R*.
  double overlap_ratio = 0.1;
  /// Largest step of a particle's fluctuating motion, in units of the smallest radius R_min: a
  /// contact is resolved over many steps only while a sphere moves a small fraction of a radius
  /// per step. Checked at no cost on the displacement the neighbour list already tracks: since
  /// every particle is within skin/2 of its position at the last rebuild before a step, a
  /// displacement beyond skin/2 + ratio·R_min after it means a step longer than ratio·R_min; a
  /// step longer than ratio·R_min + skin is always caught.
  double step_displacement_ratio = 0.1;

  /// No checks beyond non-finite states (e.g. geometric tests with arbitrary overlaps).
  static BlowUpBounds off() {
    BlowUpBounds bounds;
    bounds.overlap_ratio = HUGE_VAL;
    bounds.step_displacement_ratio = HUGE_VAL;
    return bounds;
  }
};

/// Thrown when a step leaves the bounds of a sane state (a blow-up): a non-finite position or
/// velocity, an overlap beyond BlowUpBounds::overlap_ratio, or a step displacement beyond
/// BlowUpBounds::step_displacement_ratio. The message names the step, the quantity, the
/// particles (packing order), the value and the bound.
class NumericalBlowUp : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The scene as the diagnostics read it (particles in the simulation's order).
struct BlowUpScene {
  std::int64_t step = 0;   ///< the step that failed
  double time_step = 0.0;  ///< Δt, s
  BlowUpBounds bounds;
  std::span<const PositionRadius> positions;
  std::span<const VelocityMass> velocities;
  std::span<const Vec3> forces;  ///< net force of the step, N
  std::span<const std::uint32_t> original_index;
  const VerletList* list = nullptr;
  Vec3 edges;               ///< cell edges, m
  double min_radius = 0.0;  ///< R_min, m
};

/// Throws NumericalBlowUp for the pair with the largest α/(Ri+Rj) (or a non-finite one).
[[noreturn, gnu::cold]] void throw_overlap_blow_up(const BlowUpScene& scene);
/// Throws NumericalBlowUp for the particle with the largest step |v′|Δt (or a non-finite state).
[[noreturn, gnu::cold]] void throw_step_blow_up(const BlowUpScene& scene);

}  // namespace triax
