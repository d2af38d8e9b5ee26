#include "engine/dynamics/work_chunks.h"

#include "engine/core/lanes.h"

namespace triax {

void plan_chunks(std::vector<WorkChunk>& chunks, int threads, const VerletList& list,
                 const std::vector<std::uint32_t>& pair_first, const std::vector<std::uint32_t>& pair_second,
                 std::size_t force_slots, RangeSplitter& planning_threads) {
  const std::size_t n = list.particle_count();
  const std::size_t pairs = list.pair_count();
  const std::size_t blocks = block_count((pairs + kLanes - 1) / kLanes);
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), blocks);
  const std::size_t pairs_per_block = kBlockBatches * kLanes;
  const std::uint32_t* row = list.row_begins().data();
  const std::uint32_t* column_begin = list.column_begin_data();
  const std::uint32_t* column = list.column_pair_data();
  chunks.resize(count);
  for (std::size_t c = 0; c < count; ++c) {
    WorkChunk& chunk = chunks[c];
    chunk.block_begin = c * blocks / count;
    chunk.block_end = (c + 1) * blocks / count;
    const auto first_particle_from = [&](std::size_t block) {
      if (block >= blocks) return n;
      return static_cast<std::size_t>(std::lower_bound(row, row + n, block * pairs_per_block) - row);
    };
    chunk.particle_begin = c == 0 ? 0 : first_particle_from(chunk.block_begin);
    chunk.particle_end = c + 1 == count ? n : first_particle_from(chunk.block_end);
    chunk.pair_phase.clear();
    chunk.integration.clear();
    chunk.last_span_first = count > 1;
  }
  if (count == 1) return;  // nothing crosses
  const auto pair_range = [&](std::size_t block) {
    return std::pair{std::min(pairs, block * pairs_per_block), std::min(pairs, (block + 1) * pairs_per_block)};
  };
  const auto line_of = [](std::size_t pair, std::size_t component) {
    return static_cast<std::uint32_t>((kDoublesPerForce * pair + component) / kDoublesPerLine);
  };
  const std::size_t lines = (kDoublesPerForce * force_slots + kDoublesPerLine - 1) / kDoublesPerLine;
  // Reads: what each unit touches first of the records other chunks write.
  planning_threads.for_ranges(count, 1, [&](std::size_t c, std::size_t) {
    WorkChunk& chunk = chunks[c];
    const auto remote_particle = [&](std::uint32_t i) { return i < chunk.particle_begin || i >= chunk.particle_end; };
    std::vector<std::uint8_t> seen(n, 0);
    for (std::size_t b = chunk.block_begin; b < chunk.block_end; ++b) {
      const auto [begin, end] = pair_range(b);
      for (std::size_t p = begin; p < end; ++p)
        for (const std::uint32_t i : {pair_first[p], pair_second[p]})
          if (remote_particle(i) && !std::exchange(seen[i], 1)) chunk.pair_phase.reads.push_back(i);
      chunk.pair_phase.close_reads();
    }
    const std::size_t own_begin = pair_range(chunk.block_begin).first, own_end = pair_range(chunk.block_end - 1).second;
    std::vector<std::uint8_t> seen_line(lines, 0);
    const auto add_force = [&](std::uint32_t p) {
      if (p >= own_begin && p < own_end) return;
      for (const std::uint32_t line : {line_of(p, 0), line_of(p, kDoublesPerForce - 1)})
        if (!std::exchange(seen_line[line], 1)) chunk.integration.reads.push_back(line);
    };
    for (std::size_t u = 0; u < chunk.spans(); ++u) {
      const auto [begin, end] = chunk.span(u);
      for (std::size_t i = begin; i < end; ++i) {
        for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) add_force(p);
        for (std::uint32_t k = column_begin[i]; k < column_begin[i + 1]; ++k) add_force(column[k]);
      }
      chunk.integration.close_reads();
    }
  });
  // Writes: the records each unit writes that another chunk reads.
  std::vector<std::uint8_t> read_elsewhere(n, 0), line_read_elsewhere(lines, 0);
  for (const WorkChunk& chunk : chunks) {
    for (const std::uint32_t i : chunk.pair_phase.reads) read_elsewhere[i] = 1;
    for (const std::uint32_t line : chunk.integration.reads) line_read_elsewhere[line] = 1;
  }
  planning_threads.for_ranges(count, 1, [&](std::size_t c, std::size_t) {
    WorkChunk& chunk = chunks[c];
    std::vector<std::uint32_t>& writes = chunk.pair_phase.writes;
    for (std::size_t b = chunk.block_begin; b < chunk.block_end; ++b) {
      const auto [begin, end] = pair_range(b);
      if (begin < end) {
        // A line shared with the previous block was listed there.
        const std::uint32_t first = line_of(begin, 0), last = line_of(end - 1, kDoublesPerForce - 1);
        for (std::uint32_t line = first; line <= last; ++line)
          if (line_read_elsewhere[line] && (writes.empty() || writes.back() < line)) writes.push_back(line);
      }
      chunk.pair_phase.close_writes();
    }
    for (std::size_t u = 0; u < chunk.spans(); ++u) {
      const auto [begin, end] = chunk.span(u);
      for (std::size_t i = begin; i < end; ++i)
        if (read_elsewhere[i]) chunk.integration.writes.push_back(static_cast<std::uint32_t>(i));
      chunk.integration.close_writes();
    }
  });
}

}  // namespace triax
