#pragma once
// Stage 1 of docs/model.md#protocol: a random non-overlapping gas of the PSD in a cubic periodic cell.
#include <cstdint>

#include "engine/particles/packing.h"
#include "engine/protocol/case_description.h"

namespace triax {

/// Spheres of the case's PSD scaled to its particle count, at random positions (RNG seeded by
/// the case seed), then pushed apart until no two overlap. Deterministic for a given case.
/// Throws if the solid fraction is unreachable.
Packing generate_gas(const CaseDescription& description);

}  // namespace triax
