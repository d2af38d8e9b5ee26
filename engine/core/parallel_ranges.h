#pragma once
// Where a loop over independent elements runs: on TBB's threads (the default of the neighbour
// search's callers) or on a scene's own thread team (engine/dynamics/thread_team.h), so that the
// rebuild of a scene's neighbour list does not wake TBB's threads beside the team's.
#include <algorithm>
#include <cstddef>
#include <type_traits>
#include <vector>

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
  /// The largest of 0 and value(i) over i in [0, n), the ranges of `grain` elements perhaps at
  /// once on different threads (a maximum does not depend on the split).
  template <class Value>
  double max_over(std::size_t n, std::size_t grain, const Value& value) {
    std::vector<double> range_max(range_count(n, grain), 0.0);
    for_ranges(n, grain, [&](std::size_t begin, std::size_t end) {
      double m = 0.0;
      for (std::size_t i = begin; i < end; ++i) m = std::max(m, value(i));
      range_max[begin / grain] = m;
    });
    double largest = 0.0;
    for (const double m : range_max) largest = std::max(largest, m);
    return largest;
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
