#include "engine/dynamics/work_chunks.h"

#include "engine/core/lanes.h"

namespace triax {

std::size_t plan_chunks(std::vector<WorkChunk>& chunks, int threads, const VerletList& list,
                        const std::vector<std::uint32_t>& pair_first, const std::vector<std::uint32_t>& pair_second,
                        std::size_t first_export_slot, std::vector<std::uint32_t>& export_slot,
                        RangeSplitter& planning_threads) {
  const std::size_t n = list.particle_count();
  const std::size_t pairs = list.pair_count();
  const std::size_t blocks = block_count((pairs + kLanes - 1) / kLanes);
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), blocks);
  const std::size_t pairs_per_block = kBlockBatches * kLanes;
  const std::uint32_t* row = list.row_begins().data();
  const std::uint32_t* column_begin = list.column_begin_data();
  const std::uint32_t* column = list.column_pair_data();
  export_slot.assign(pairs, kNoExport);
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
    chunk.export_begin.assign(chunk.block_end - chunk.block_begin + 1, 0);
    chunk.exports.clear();
    chunk.last_span_first = count > 1;
  }
  if (count == 1) return first_export_slot;  // nothing crosses
  const auto pair_range = [&](std::size_t block) {
    return std::pair{std::min(pairs, block * pairs_per_block), std::min(pairs, (block + 1) * pairs_per_block)};
  };
  const auto own_pairs = [&](const WorkChunk& chunk) {
    return std::pair{pair_range(chunk.block_begin).first, pair_range(chunk.block_end - 1).second};
  };
  const auto line_of = [](std::size_t slot, std::size_t component) {
    return static_cast<std::uint32_t>((kDoublesPerForce * slot + component) / kDoublesPerLine);
  };
  // The pairs whose forces particles of another chunk gather, per gathering chunk.
  std::vector<std::vector<std::uint32_t>> gathered_elsewhere(count);
  planning_threads.for_ranges(count, 1, [&](std::size_t c, std::size_t) {
    const auto [own_begin, own_end] = own_pairs(chunks[c]);
    const auto add = [&](std::uint32_t p) {
      if (p < own_begin || p >= own_end) gathered_elsewhere[c].push_back(p);
    };
    for (std::size_t i = chunks[c].particle_begin; i < chunks[c].particle_end; ++i) {
      for (std::uint32_t p = row[i]; p < row[i + 1]; ++p) add(p);
      for (std::uint32_t k = column_begin[i]; k < column_begin[i + 1]; ++k) add(column[k]);
    }
  });
  // Their export slots: per computing chunk, in pair order, from a line of their own.
  constexpr std::size_t kSlotsPerLine = kDoublesPerLine;  // 8 slots of 3 doubles: 3 whole lines
  std::vector<std::uint8_t> exported(pairs, 0);
  for (const std::vector<std::uint32_t>& gathered : gathered_elsewhere)
    for (const std::uint32_t p : gathered) exported[p] = 1;
  std::size_t slot = first_export_slot;
  for (WorkChunk& chunk : chunks) {
    slot = (slot + kSlotsPerLine - 1) / kSlotsPerLine * kSlotsPerLine;
    for (std::size_t b = chunk.block_begin; b < chunk.block_end; ++b) {
      const auto [begin, end] = pair_range(b);
      for (std::size_t p = begin; p < end; ++p) {
        if (!exported[p]) continue;
        export_slot[p] = static_cast<std::uint32_t>(slot);
        chunk.exports.push_back({static_cast<std::uint32_t>(p), static_cast<std::uint32_t>(slot)});
        ++slot;
      }
      chunk.export_begin[b - chunk.block_begin + 1] = static_cast<std::uint32_t>(chunk.exports.size());
    }
  }
  const std::size_t export_end = slot;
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
    const auto [own_begin, own_end] = own_pairs(chunk);
    std::vector<std::uint8_t> seen_line((kDoublesPerForce * export_end + kDoublesPerLine - 1) / kDoublesPerLine, 0);
    const auto add_force = [&](std::uint32_t p) {
      if (p >= own_begin && p < own_end) return;
      for (const std::uint32_t line : {line_of(export_slot[p], 0), line_of(export_slot[p], kDoublesPerForce - 1)})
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
  std::vector<std::uint8_t> read_elsewhere(n, 0);
  for (const WorkChunk& chunk : chunks)
    for (const std::uint32_t i : chunk.pair_phase.reads) read_elsewhere[i] = 1;
  planning_threads.for_ranges(count, 1, [&](std::size_t c, std::size_t) {
    WorkChunk& chunk = chunks[c];
    std::vector<std::uint32_t>& writes = chunk.pair_phase.writes;
    for (std::size_t u = 0; u + 1 < chunk.export_begin.size(); ++u) {
      for (std::uint32_t k = chunk.export_begin[u]; k < chunk.export_begin[u + 1]; ++k)
        for (const std::uint32_t line :
             {line_of(chunk.exports[k].slot, 0), line_of(chunk.exports[k].slot, kDoublesPerForce - 1)})
          if (writes.empty() || writes.back() < line) writes.push_back(line);  // slots ascend
      chunk.pair_phase.close_writes();
    }
    for (std::size_t u = 0; u < chunk.spans(); ++u) {
      const auto [begin, end] = chunk.span(u);
      for (std::size_t i = begin; i < end; ++i)
        if (read_elsewhere[i]) chunk.integration.writes.push_back(static_cast<std::uint32_t>(i));
      chunk.integration.close_writes();
    }
  });
  return export_end;
}

}  // namespace triax
