#pragma once
// Where a loop over independent elements runs: on TBB's threads (the default of the neighbour
// search's callers) or on a scene's own thread team (engine/dynamics/thread_team.h), so that the
// rebuild of a scene's neighbour list does not wake TBB's threads beside the team's.
#include <cstddef>
#include <type_traits>

namespace triax {

class RangeSplitter {
 public:
  /// Calls body(begin, end) once for each range [k·grain, min(n, (k + 1)·grain)), k = 0, 1, ...,
  /// perhaps several at once on different threads, and returns when all are done: for loops whose
  /// result does not depend on the split (a loop may keep one partial result per range).
  template <class Body>
  void for_ranges(std::size_t n, std::size_t grain, const Body& body) {
    run_ranges(
        n, grain, [](const void* f, std::size_t begin, std::size_t end) { (*static_cast<const Body*>(f))(begin, end); },
        &body);
  }
  /// The number of ranges for_ranges(n, grain, ...) makes.
  [[nodiscard]] static std::size_t range_count(std::size_t n, std::size_t grain) { return (n + grain - 1) / grain; }

 protected:
  using RangeCall = void (*)(const void* body, std::size_t begin, std::size_t end);
  ~RangeSplitter() = default;
  virtual void run_ranges(std::size_t n, std::size_t grain, RangeCall call, const void* body) = 0;
};

/// The ranges on TBB's threads of the calling task arena.
RangeSplitter& tbb_ranges();

}  // namespace triax
