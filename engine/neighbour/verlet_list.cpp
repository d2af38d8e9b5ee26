#include "engine/neighbour/verlet_list.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace triax {
namespace {

struct BinGrid {
  std::array<int, 3> count{};
  std::vector<std::uint32_t> bin_begin;  // CSR over bins
  std::vector<std::uint32_t> members;    // particle indices, increasing within a bin

  [[nodiscard]] int bin_of(const Vec3& s, int k) const {
    int b = static_cast<int>(s[k] * count[k]);
    return std::clamp(b, 0, count[k] - 1);
  }
  [[nodiscard]] int linear(int bx, int by, int bz) const { return (bz * count[1] + by) * count[0] + bx; }
};

BinGrid bin_particles(const std::vector<Vec3>& scaled, const Vec3& edges, double bin_size) {
  BinGrid grid;
  for (int k = 0; k < 3; ++k) grid.count[k] = std::max(1, static_cast<int>(edges[k] / bin_size));
  const std::size_t bins = static_cast<std::size_t>(grid.count[0]) * grid.count[1] * grid.count[2];
  std::vector<std::uint32_t> bin_index(scaled.size());
  grid.bin_begin.assign(bins + 1, 0);
  for (std::size_t i = 0; i < scaled.size(); ++i) {
    const Vec3& s = scaled[i];
    bin_index[i] = static_cast<std::uint32_t>(grid.linear(grid.bin_of(s, 0), grid.bin_of(s, 1), grid.bin_of(s, 2)));
    ++grid.bin_begin[bin_index[i] + 1];
  }
  std::partial_sum(grid.bin_begin.begin(), grid.bin_begin.end(), grid.bin_begin.begin());
  grid.members.resize(scaled.size());
  std::vector<std::uint32_t> fill(grid.bin_begin.begin(), grid.bin_begin.end() - 1);
  for (std::size_t i = 0; i < scaled.size(); ++i) grid.members[fill[bin_index[i]]++] = static_cast<std::uint32_t>(i);
  return grid;
}

/// The distinct bins at offsets −1, 0, +1 along one axis (fewer when the axis has < 3 bins).
struct NeighbourBins {
  std::array<int, 3> bins{};
  int count = 0;
};
std::vector<NeighbourBins> neighbour_bins(int count) {
  std::vector<NeighbourBins> table(static_cast<std::size_t>(count));
  for (int bin = 0; bin < count; ++bin) {
    NeighbourBins& out = table[static_cast<std::size_t>(bin)];
    for (int d = -1; d <= 1; ++d) {
      const int b = ((bin + d) % count + count) % count;
      if (std::find(out.bins.begin(), out.bins.begin() + out.count, b) == out.bins.begin() + out.count)
        out.bins[static_cast<std::size_t>(out.count++)] = b;
    }
  }
  return table;
}

/// The nearest image of j seen from i, if it lies within Ri + Rj + range_padding.
inline bool within_range(const Vec3& si, const Vec3& sj, double range, const Vec3& edges, ImageShift& shift) {
  Vec3 d = sj - si;
  const double sx = -std::nearbyint(d.x), sy = -std::nearbyint(d.y), sz = -std::nearbyint(d.z);
  d += Vec3{sx, sy, sz};
  const Vec3 l = hadamard(d, edges);
  if (!(norm2(l) < range * range)) return false;
  shift.x = static_cast<std::int8_t>(sx);
  shift.y = static_cast<std::int8_t>(sy);
  shift.z = static_cast<std::int8_t>(sz);
  return true;
}

}  // namespace

void VerletList::build(const std::vector<Vec3>& scaled, const std::vector<double>& radii, const Vec3& edges,
                       double range_padding, RangeSplitter& threads) {
  const std::size_t n = scaled.size();
  const double max_radius = n ? *std::max_element(radii.begin(), radii.end()) : 0.0;
  const double bin_size = 2.0 * max_radius + range_padding;
  const BinGrid grid = bin_particles(scaled, edges, bin_size);

  const std::array<std::vector<NeighbourBins>, 3> stencil{neighbour_bins(grid.count[0]), neighbour_bins(grid.count[1]),
                                                          neighbour_bins(grid.count[2])};
  auto& rows = candidate_rows_;
  rows.resize(n);
  threads.for_ranges(n, 64, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i != end; ++i) {
      const Vec3& si = scaled[i];
      auto& row = rows[i];
      row.clear();
      const NeighbourBins& xs = stencil[0][static_cast<std::size_t>(grid.bin_of(si, 0))];
      const NeighbourBins& ys = stencil[1][static_cast<std::size_t>(grid.bin_of(si, 1))];
      const NeighbourBins& zs = stencil[2][static_cast<std::size_t>(grid.bin_of(si, 2))];
      for (int cz = 0; cz < zs.count; ++cz)
        for (int cy = 0; cy < ys.count; ++cy)
          for (int cx = 0; cx < xs.count; ++cx) {
            const int bin = grid.linear(xs.bins[cx], ys.bins[cy], zs.bins[cz]);
            for (std::uint32_t m = grid.bin_begin[bin]; m < grid.bin_begin[bin + 1]; ++m) {
              const std::uint32_t j = grid.members[m];
              if (j == i || !row_lists(i, j, n)) continue;
              ImageShift shift;
              if (within_range(si, scaled[j], radii[i] + radii[j] + range_padding, edges, shift))
                row.push_back({j, shift});
            }
          }
      std::sort(row.begin(), row.end(), [](const Candidate& a, const Candidate& b) { return a.j < b.j; });
    }
  });
  assemble_rows(threads);
}

void VerletList::build_from(const VerletList& candidates, const std::vector<Vec3>& scaled,
                            const std::vector<double>& radii, const Vec3& edges, double range_padding,
                            RangeSplitter& threads) {
  const std::size_t n = scaled.size();
  if (candidates.particle_count() != n)
    throw std::invalid_argument("neighbour list: the candidate list is for another particle count");
  auto& rows = candidate_rows_;
  rows.resize(n);
  threads.for_ranges(n, 256, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i != end; ++i) {
      auto& row = rows[i];
      row.clear();
      const Vec3& si = scaled[i];
      for (std::uint32_t p = candidates.row_begin_[i]; p < candidates.row_begin_[i + 1]; ++p) {
        const std::uint32_t j = candidates.second_[p];
        ImageShift shift;
        if (within_range(si, scaled[j], radii[i] + radii[j] + range_padding, edges, shift)) row.push_back({j, shift});
      }
    }
  });
  assemble_rows(threads);
}

void VerletList::assemble_rows(RangeSplitter& threads) {
  const auto& rows = candidate_rows_;
  const std::size_t n = rows.size();
  row_begin_.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) row_begin_[i + 1] = row_begin_[i] + static_cast<std::uint32_t>(rows[i].size());
  second_.resize(row_begin_[n]);
  shift_.resize(row_begin_[n]);
  threads.for_ranges(n, 1024, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i != end; ++i) {
      std::uint32_t p = row_begin_[i];
      for (const Candidate& c : rows[i]) {
        second_[p] = c.j;
        shift_[p] = c.shift;
        ++p;
      }
    }
  });

  build_columns();
}

void VerletList::assign(std::vector<std::uint32_t> row_begin, std::vector<std::uint32_t> second,
                        std::vector<ImageShift> shift) {
  if (row_begin.empty() || second.size() != shift.size() || row_begin.back() != second.size())
    throw std::invalid_argument("neighbour list: inconsistent saved rows");
  row_begin_ = std::move(row_begin);
  second_ = std::move(second);
  shift_ = std::move(shift);
  build_columns();
}

void VerletList::build_columns() {
  // Transpose: for each j, the pairs in which it is second, in increasing pair order.
  const std::size_t n = row_begin_.size() - 1;
  column_begin_.assign(n + 1, 0);
  for (std::uint32_t j : second_) ++column_begin_[j + 1];
  std::partial_sum(column_begin_.begin(), column_begin_.end(), column_begin_.begin());
  column_pair_.resize(second_.size());
  std::vector<std::uint32_t> fill(column_begin_.begin(), column_begin_.end() - 1);
  for (std::uint32_t p = 0; p < second_.size(); ++p) column_pair_[fill[second_[p]]++] = p;
}

void VerletList::match(const VerletList& previous, std::vector<std::int64_t>& from, RangeSplitter& threads) const {
  from.assign(second_.size(), -1);
  if (previous.particle_count() != particle_count()) return;
  const std::size_t n = particle_count();
  threads.for_ranges(n, 1024, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i != end; ++i) {
      std::uint32_t q = previous.row_begin_[i];
      const std::uint32_t q_end = previous.row_begin_[i + 1];
      for (std::uint32_t p = row_begin_[i]; p < row_begin_[i + 1]; ++p) {
        while (q < q_end && previous.second_[q] < second_[p]) ++q;
        if (q < q_end && previous.second_[q] == second_[p]) from[p] = q;
      }
    }
  });
}

std::vector<std::uint32_t> spatial_order(const std::vector<Vec3>& scaled, const Vec3& edges, double bin_size) {
  const BinGrid grid = bin_particles(scaled, edges, bin_size);
  return grid.members;
}

}  // namespace triax
