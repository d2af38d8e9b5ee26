#pragma once
// Stage 1 of docs/model.md#protocol: a random non-overlapping gas of the PSD in a cubic periodic cell.
#include <cstdint>
#include <vector>

#include "engine/particles/packing.h"
#include "engine/protocol/case_description.h"

namespace triax {

/// Spheres of the case's PSD scaled to its particle count, at random positions (RNG seeded by
/// the case seed), then pushed apart until no two overlap. Deterministic for a given case.
/// Throws if the solid fraction is unreachable.
/// With gas_velocity > 0 the spheres move: each velocity component Gaussian of that standard
/// deviation (m/s), the mass-weighted mean removed.
Packing generate_gas(const CaseDescription& description);

/// The gas's random velocities for spheres of `radii` (m), m/s: deterministic for a given case.
std::vector<Vec3> gas_velocities(const std::vector<double>& radii, const CaseDescription& description);

}  // namespace triax
