#pragma once
// Cell-list-built Verlet half list for a periodic cuboid: every pair whose nearest-image distance
// is below Ri + Rj + reach + skin, once, in the row that row_lists() names, in compressed rows
// sorted by j, with the periodic image of j stored as an integer shift so the branch vector is
// exact while the cell deforms.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/core/parallel_ranges.h"
#include "engine/core/vec3.h"

namespace triax {

/// Integer periodic image of j relative to i: l = L ⊙ (s_j − s_i + shift).
struct ImageShift {
  std::int8_t x = 0, y = 0, z = 0;
  friend bool operator==(const ImageShift&, const ImageShift&) = default;
};

/// Whether row i lists the pair {i, j} (i ≠ j) of a list of n particles — else row j does: the
/// row of the particle from which the other lies less than half the order ahead, cyclically.
/// In the spatial order (slabs along z), the pairs across a slab's upper face sit in its own last
/// rows, those across the lower face in the previous slab's — also across the cell's periodic
/// face — so a split of the rows into runs gives each run the same share of the pairs that reach
/// into another run.
[[nodiscard]] constexpr bool row_lists(std::size_t i, std::size_t j, std::size_t n) {
  const std::size_t ahead = (j + n - i) % n;
  return ahead < n - ahead || (ahead == n - ahead && i < j);
}

class VerletList {
 public:
  /// Builds the list. `scaled` are positions in cell units, each component in [0, 1);
  /// `edges` the cell edges (m); pairs within Ri + Rj + `range_padding` (m) are listed.
  /// Rows are built in parallel on `threads`; the result does not depend on them.
  void build(const std::vector<Vec3>& scaled, const std::vector<double>& radii, const Vec3& edges, double range_padding,
             RangeSplitter& threads = tbb_ranges());

  /// The list build() would make from the same arguments (the same pairs, image shifts and
  /// order), searched among the pairs of `candidates` instead of the bins: `candidates` must hold
  /// every pair within Ri + Rj + range_padding of these positions (e.g. a list built with a
  /// larger padding from positions that have moved little since).
  void build_from(const VerletList& candidates, const std::vector<Vec3>& scaled, const std::vector<double>& radii,
                  const Vec3& edges, double range_padding, RangeSplitter& threads = tbb_ranges());
  [[nodiscard]] std::size_t pair_count() const { return second_.size(); }
  [[nodiscard]] std::size_t particle_count() const { return row_begin_.empty() ? 0 : row_begin_.size() - 1; }
  /// Pairs whose first particle is i: [row_begin(i), row_begin(i + 1)).
  [[nodiscard]] std::uint32_t row_begin(std::size_t i) const { return row_begin_[i]; }
  [[nodiscard]] std::uint32_t second(std::size_t pair) const { return second_[pair]; }
  [[nodiscard]] const ImageShift& shift(std::size_t pair) const { return shift_[pair]; }
  /// Pairs whose second particle is j, in increasing pair order: indices into the pair arrays.
  [[nodiscard]] std::uint32_t column_begin(std::size_t j) const { return column_begin_[j]; }
  [[nodiscard]] std::uint32_t column_pair(std::size_t k) const { return column_pair_[k]; }

  [[nodiscard]] const std::vector<std::uint32_t>& row_begins() const { return row_begin_; }
  [[nodiscard]] const std::vector<std::uint32_t>& seconds() const { return second_; }
  [[nodiscard]] const std::vector<ImageShift>& shifts() const { return shift_; }
  [[nodiscard]] const std::uint32_t* column_begin_data() const { return column_begin_.data(); }
  [[nodiscard]] const std::uint32_t* column_pair_data() const { return column_pair_.data(); }

  /// Restores a list saved from row_begins(), seconds() and shifts() (e.g. from a checkpoint).
  void assign(std::vector<std::uint32_t> row_begin, std::vector<std::uint32_t> second, std::vector<ImageShift> shift);

  /// For each new pair, the index of the same (i, j) pair in `previous`, or -1 if it is new.
  /// `from` is resized to the pair count (its memory reused).
  void match(const VerletList& previous, std::vector<std::int64_t>& from, RangeSplitter& threads = tbb_ranges()) const;

 private:
  void build_columns();
  /// Rows, pairs and columns from the candidate rows of the last build.
  void assemble_rows(RangeSplitter& threads);

  /// Per-particle candidate buffers of the last build, kept to reuse their memory.
  struct Candidate {
    std::uint32_t j;
    ImageShift shift;
  };
  std::vector<std::vector<Candidate>> candidate_rows_;

  std::vector<std::uint32_t> row_begin_;
  std::vector<std::uint32_t> second_;
  std::vector<ImageShift> shift_;
  std::vector<std::uint32_t> column_begin_;
  std::vector<std::uint32_t> column_pair_;
};

/// Orders particles so that spatial neighbours are close in memory: by cell-list bin, bins in
/// row-major order. Returns the permutation new → old.
std::vector<std::uint32_t> spatial_order(const std::vector<Vec3>& scaled, const Vec3& edges, double bin_size);

}  // namespace triax
