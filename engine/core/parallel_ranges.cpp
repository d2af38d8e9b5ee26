#include "engine/core/parallel_ranges.h"

#include <algorithm>

#include <tbb/parallel_for.h>

namespace triax {
namespace {

class TbbRanges final : public RangeSplitter {
 protected:
  void run_ranges(std::size_t n, std::size_t grain, RangeCall call, const void* body) override {
    tbb::parallel_for(std::size_t{0}, range_count(n, grain),
                      [&](std::size_t k) { call(body, k * grain, std::min(n, (k + 1) * grain)); });
  }
};

}  // namespace

RangeSplitter& tbb_ranges() {
  static TbbRanges ranges;  // stateless
  return ranges;
}

}  // namespace triax
