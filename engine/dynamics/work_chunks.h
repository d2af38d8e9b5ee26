#pragma once
// How a step is split between threads (docs/performance.md, "Two threads"): the pair blocks and
// particle spans of each thread's chunk, and the records that cross between cores, which a chunk
// asks for with prefetches spread over each phase. Planned once per neighbour-list rebuild; it
// only changes where data sit and the order of independent updates, never a result.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "engine/core/parallel_ranges.h"
#include "engine/core/vec3.h"
#include "engine/neighbour/verlet_list.h"

namespace triax {

/// Pair batches per block: the unit of the pair loop's sums, fixed whatever the thread count.
inline constexpr std::size_t kBlockBatches = 64;
/// Particles per span: the integration's unit of transfers.
inline constexpr std::size_t kSpanParticles = 256;
/// Units (blocks, spans) ahead of the running one whose transfers a chunk has asked for.
inline constexpr std::size_t kTransferLead = 2;
inline constexpr std::size_t kDoublesPerRecord = 4;  ///< PositionRadius, VelocityMass
inline constexpr std::size_t kDoublesPerLine = 64 / sizeof(double);
inline constexpr std::size_t kDoublesPerForce = sizeof(Vec3) / sizeof(double);
inline std::size_t block_count(std::size_t batches) {
  return std::max<std::size_t>(1, (batches + kBlockBatches - 1) / kBlockBatches);
}

/// The records of one phase of a chunk that cross between cores, listed under the unit of work
/// (a pair block, a span of particles) that first touches them. `reads` were written by another
/// core since this one last read them; `writes` were read by another core since this one last
/// wrote them.
struct Transfers {
  std::vector<std::uint32_t> read_begin, reads;    ///< per unit + 1: its range of reads
  std::vector<std::uint32_t> write_begin, writes;  ///< per unit + 1: its range of writes
  [[nodiscard]] std::size_t units() const { return read_begin.empty() ? 0 : read_begin.size() - 1; }
  void clear() {  // no units
    read_begin.assign(1, 0);
    write_begin.assign(1, 0);
    reads.clear();
    writes.clear();
  }
  /// Ends the current unit's reads (the planner lists all units' reads, then all units' writes).
  void close_reads() { read_begin.push_back(static_cast<std::uint32_t>(reads.size())); }
  void close_writes() { write_begin.push_back(static_cast<std::uint32_t>(writes.size())); }
  /// How far a phase has asked for its transfers.
  struct Cursor {
    std::uint32_t reads = 0, writes = 0;
  };
  /// Before the chunk runs `unit`: asks for every record that the units up to unit +
  /// kTransferLead touch, and for at least an even share of the whole list, so that the
  /// requests stay spread over the phase instead of bunched before the units that need them.
  /// read(record) and write(record) issue the prefetches; none waits for its data.
  template <class Read, class Write>
  void ask_before(std::size_t unit, Cursor& asked, Read&& read, Write&& write) const {
    const std::size_t count = units();
    if (count == 0) return;
    const std::size_t ahead = std::min(count, unit + 1 + kTransferLead);
    const auto due = [&](const std::vector<std::uint32_t>& begin) {
      const std::size_t even_share = (begin[count] * (unit + 1) + count - 1) / count;
      return static_cast<std::uint32_t>(std::max<std::size_t>(begin[ahead], even_share));
    };
    for (const std::uint32_t end = due(read_begin); asked.reads < end; ++asked.reads) read(reads[asked.reads]);
    for (const std::uint32_t end = due(write_begin); asked.writes < end; ++asked.writes) write(writes[asked.writes]);
  }
};

/// A pair force that particles of another chunk gather, copied after the block that computes it
/// to a slot beyond the list's (WorkChunk::exports).
struct ForceExport {
  std::uint32_t pair, slot;
};
inline constexpr std::uint32_t kNoExport = ~std::uint32_t{0};

/// One thread's share of a step: a contiguous run of pair blocks and the particles whose rows
/// start in it. A chunk's last pairs read the first particles of the next chunk, which then
/// gather those pairs' forces (rows run forward in the spatial order, cyclically: row_lists), so
/// every chunk has the same share of the records that cross (the pair forces through export
/// slots of their own). Those records were written or read on another core in the previous
/// phase. Waiting for them one by one inside the force kernel or the gather would stall the
/// chunk for each; instead the chunk asks for them with prefetches spread over the phase
/// (Transfers::ask_before), and integrates its spans from the last to the first, so that the
/// spans with transfers come last (on one thread, with no transfers, forward: the hardware
/// prefetchers run on across spans). This only changes where data sit and the order of
/// independent updates, never a result.
struct WorkChunk {
  std::size_t block_begin = 0, block_end = 0;        ///< pair blocks [begin, end)
  std::size_t particle_begin = 0, particle_end = 0;  ///< particles integrated [begin, end)
  Transfers pair_phase;   ///< per block: particles (position, velocity) read; export lines written
  Transfers integration;  ///< per span, in integration order: export lines read; particles written
  /// The forces of this chunk's pairs that other chunks gather, per block (export_begin: per
  /// block + 1 its range), copied to slots side by side: the lines that cross then hold only
  /// those (in the pairs' own slots, among the chunk's other pairs, they took twice the lines on
  /// the reference scene: 332 against 170 per chunk and step).
  std::vector<std::uint32_t> export_begin;
  std::vector<ForceExport> exports;
  [[nodiscard]] std::size_t spans() const {
    return (particle_end - particle_begin + kSpanParticles - 1) / kSpanParticles;
  }
  bool last_span_first = false;  ///< integration order: with transfers, from the last span to the first
  /// Particles of the integration's unit u.
  [[nodiscard]] std::pair<std::size_t, std::size_t> span(std::size_t unit) const {
    const std::size_t begin = particle_begin + (last_span_first ? spans() - 1 - unit : unit) * kSpanParticles;
    return {begin, std::min(particle_end, begin + kSpanParticles)};
  }
};

/// One chunk per thread (at most `threads`), pair blocks split evenly; the pair forces that cross
/// between chunks, each given an export slot (export_slot, per pair: kNoExport for the others)
/// from `first_export_slot` on; the transfers of each chunk's units. `pair_first`, `pair_second`
/// are the pairs' particles (padded to whole lane batches); the chunks are planned at once on
/// `planning_threads`. Returns the end of the export slots.
std::size_t plan_chunks(std::vector<WorkChunk>& chunks, int threads, const VerletList& list,
                        const std::vector<std::uint32_t>& pair_first, const std::vector<std::uint32_t>& pair_second,
                        std::size_t first_export_slot, std::vector<std::uint32_t>& export_slot,
                        RangeSplitter& planning_threads);

}  // namespace triax
