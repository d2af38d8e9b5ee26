// The split of a step between threads (engine/dynamics/work_chunks.h): the chunks cover the pair
// blocks and the particles once, in order; the pair forces that particles of another chunk
// gather, and only those, get export slots of their own; every record that crosses between
// chunks is listed under the unit (a pair block, a span of particles) that first touches it —
// recomputed here from the list by brute force.
#include "engine/dynamics/work_chunks.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <set>
#include <vector>

#include "engine/core/lanes.h"
#include "engine/neighbour/verlet_list.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

/// A random packing's list in the spatial order, and the pairs' particles padded to whole lane
/// batches (as the scene keeps them).
struct ListedScene {
  VerletList list;
  std::vector<std::uint32_t> first, second;
};

ListedScene listed_scene() {
  const Packing packing = test::random_packing(test::psd_radii(2000), 0.45, 7, false);
  const std::size_t n = packing.size();
  std::vector<Vec3> scaled(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = packing.positions[i];
    scaled[i] = {x.x / packing.cell_edges.x, x.y / packing.cell_edges.y, x.z / packing.cell_edges.z};
  }
  const double padding = 0.2 * min_radius(packing);  // m
  const std::vector<std::uint32_t> order =
      spatial_order(scaled, packing.cell_edges, 2.0 * max_radius(packing) + padding);
  std::vector<Vec3> sorted(n);
  std::vector<double> radii(n);
  for (std::size_t k = 0; k < n; ++k) {
    sorted[k] = scaled[order[k]];
    radii[k] = packing.radii[order[k]];
  }
  ListedScene scene;
  scene.list.build(sorted, radii, packing.cell_edges, padding);
  const std::size_t pairs = scene.list.pair_count();
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t p = scene.list.row_begin(i); p < scene.list.row_begin(i + 1); ++p) {
      scene.first.push_back(static_cast<std::uint32_t>(i));
      scene.second.push_back(scene.list.second(p));
    }
  while (scene.first.size() % kLanes != 0) {
    scene.first.push_back(scene.first[pairs - 1]);
    scene.second.push_back(scene.second[pairs - 1]);
  }
  return scene;
}

std::vector<std::uint32_t> listed(const std::vector<std::uint32_t>& begin, const std::vector<std::uint32_t>& records,
                                  std::size_t unit) {
  return {records.begin() + begin[unit], records.begin() + begin[unit + 1]};
}

TEST(WorkChunks, EveryRecordThatCrossesIsListedUnderTheUnitThatFirstTouchesIt) {
  const ListedScene scene = listed_scene();
  const VerletList& list = scene.list;
  const std::size_t n = list.particle_count(), pairs = list.pair_count();
  const std::size_t first_export_slot = pairs + 2;
  const std::size_t pairs_per_block = kBlockBatches * kLanes;
  const auto line_of = [](std::size_t slot, std::size_t component) {
    return static_cast<std::uint32_t>((kDoublesPerForce * slot + component) / kDoublesPerLine);
  };
  // The pairs whose forces particle i gathers: its rows, then its columns.
  const auto gathered = [&](std::size_t i) {
    std::vector<std::uint32_t> out;
    for (std::uint32_t p = list.row_begin(i); p < list.row_begin(i + 1); ++p) out.push_back(p);
    for (std::uint32_t k = list.column_begin(i); k < list.column_begin(i + 1); ++k) out.push_back(list.column_pair(k));
    return out;
  };
  std::vector<WorkChunk> chunks;
  std::vector<std::uint32_t> export_slot;
  // One thread: one chunk, nothing crosses.
  EXPECT_EQ(plan_chunks(chunks, 1, list, scene.first, scene.second, first_export_slot, export_slot, tbb_ranges()),
            first_export_slot);
  ASSERT_EQ(chunks.size(), 1u);
  EXPECT_TRUE(chunks[0].exports.empty() && chunks[0].pair_phase.reads.empty() && chunks[0].integration.reads.empty());
  EXPECT_EQ(export_slot, std::vector<std::uint32_t>(pairs, kNoExport));
  for (int threads : {2, 3}) {
    const std::size_t export_end =
        plan_chunks(chunks, threads, list, scene.first, scene.second, first_export_slot, export_slot, tbb_ranges());
    ASSERT_EQ(chunks.size(), static_cast<std::size_t>(threads));
    EXPECT_EQ(chunks.front().block_begin, 0u);
    EXPECT_EQ(chunks.front().particle_begin, 0u);
    EXPECT_EQ(chunks.back().block_end, block_count((pairs + kLanes - 1) / kLanes));
    EXPECT_EQ(chunks.back().particle_end, n);
    std::vector<std::size_t> chunk_of_particle(n), chunk_of_pair(pairs);
    for (std::size_t c = 0; c < chunks.size(); ++c) {
      if (c > 0) EXPECT_EQ(chunks[c].block_begin, chunks[c - 1].block_end);
      if (c > 0) EXPECT_EQ(chunks[c].particle_begin, chunks[c - 1].particle_end);
      for (std::size_t i = chunks[c].particle_begin; i < chunks[c].particle_end; ++i) chunk_of_particle[i] = c;
      for (std::size_t p = chunks[c].block_begin * pairs_per_block;
           p < std::min(pairs, chunks[c].block_end * pairs_per_block); ++p)
        chunk_of_pair[p] = c;
    }
    // The exports: the pairs that a particle of another chunk gathers, each in a slot of its own
    // beyond the list's; each chunk's from a line of their own.
    std::vector<bool> gathered_elsewhere(pairs, false);
    for (std::size_t i = 0; i < n; ++i)
      for (const std::uint32_t p : gathered(i))
        if (chunk_of_pair[p] != chunk_of_particle[i]) gathered_elsewhere[p] = true;
    std::set<std::uint32_t> slots;
    for (std::size_t p = 0; p < pairs; ++p) {
      EXPECT_EQ(export_slot[p] != kNoExport, gathered_elsewhere[p]) << "pair " << p;
      if (export_slot[p] == kNoExport) continue;
      EXPECT_GE(export_slot[p], first_export_slot);
      EXPECT_LT(export_slot[p], export_end);
      EXPECT_TRUE(slots.insert(export_slot[p]).second) << "slot " << export_slot[p] << " taken twice";
    }
    EXPECT_GT(slots.size(), 0u);
    for (std::size_t c = 0; c < chunks.size(); ++c) {
      const WorkChunk& chunk = chunks[c];
      ASSERT_EQ(chunk.export_begin.size(), chunk.block_end - chunk.block_begin + 1);
      if (!chunk.exports.empty())
        EXPECT_EQ(kDoublesPerForce * chunk.exports.front().slot % kDoublesPerLine, 0u) << "chunk " << c;
      for (std::size_t u = 0; u + 1 < chunk.export_begin.size(); ++u) {
        const std::size_t b = chunk.block_begin + u;
        std::vector<std::uint32_t> expected;
        for (std::size_t p = b * pairs_per_block; p < std::min(pairs, (b + 1) * pairs_per_block); ++p)
          if (gathered_elsewhere[p]) expected.push_back(static_cast<std::uint32_t>(p));
        std::vector<std::uint32_t> listed_pairs;
        for (std::uint32_t k = chunk.export_begin[u]; k < chunk.export_begin[u + 1]; ++k) {
          listed_pairs.push_back(chunk.exports[k].pair);
          EXPECT_EQ(chunk.exports[k].slot, export_slot[chunk.exports[k].pair]);
        }
        EXPECT_EQ(listed_pairs, expected) << "block " << b;
      }
    }
    // Who reads what in each phase, by brute force.
    std::vector<std::set<std::size_t>> particle_read_by(n);  // pair phase: chunks reading particle i
    for (std::size_t p = 0; p < pairs; ++p)
      for (const std::uint32_t i : {scene.first[p], scene.second[p]}) particle_read_by[i].insert(chunk_of_pair[p]);
    for (std::size_t c = 0; c < chunks.size(); ++c) {
      const WorkChunk& chunk = chunks[c];
      const std::size_t blocks = chunk.block_end - chunk.block_begin;
      ASSERT_EQ(chunk.pair_phase.units(), blocks) << threads << " threads, chunk " << c;
      ASSERT_EQ(chunk.pair_phase.write_begin.size(), blocks + 1) << threads << " threads, chunk " << c;
      ASSERT_EQ(chunk.integration.units(), chunk.spans()) << threads << " threads, chunk " << c;
      ASSERT_EQ(chunk.integration.write_begin.size(), chunk.spans() + 1) << threads << " threads, chunk " << c;
      std::set<std::uint32_t> seen_particles, seen_lines, written_lines;
      for (std::size_t u = 0; u < blocks; ++u) {
        const std::size_t b = chunk.block_begin + u;
        std::set<std::uint32_t> reads, writes;
        for (std::size_t p = b * pairs_per_block; p < std::min(pairs, (b + 1) * pairs_per_block); ++p) {
          for (const std::uint32_t i : {scene.first[p], scene.second[p]})
            if (chunk_of_particle[i] != c && seen_particles.insert(i).second) reads.insert(i);
          if (export_slot[p] != kNoExport)
            for (const std::uint32_t line : {line_of(export_slot[p], 0), line_of(export_slot[p], kDoublesPerForce - 1)})
              if (written_lines.insert(line).second) writes.insert(line);
        }
        const std::vector<std::uint32_t> listed_reads = listed(chunk.pair_phase.read_begin, chunk.pair_phase.reads, u);
        const std::vector<std::uint32_t> listed_writes =
            listed(chunk.pair_phase.write_begin, chunk.pair_phase.writes, u);
        EXPECT_EQ(std::set<std::uint32_t>(listed_reads.begin(), listed_reads.end()), reads) << "block " << b;
        EXPECT_EQ(std::set<std::uint32_t>(listed_writes.begin(), listed_writes.end()), writes) << "block " << b;
      }
      for (std::size_t u = 0; u < chunk.spans(); ++u) {
        const auto [begin, end] = chunk.span(u);
        std::set<std::uint32_t> reads, writes;
        for (std::size_t i = begin; i < end; ++i) {
          for (const std::uint32_t p : gathered(i))
            if (chunk_of_pair[p] != c)
              for (const std::uint32_t line :
                   {line_of(export_slot[p], 0), line_of(export_slot[p], kDoublesPerForce - 1)})
                if (seen_lines.insert(line).second) reads.insert(line);
          const auto& readers = particle_read_by[i];
          if (std::any_of(readers.begin(), readers.end(), [&](std::size_t r) { return r != c; }))
            writes.insert(static_cast<std::uint32_t>(i));
        }
        const std::vector<std::uint32_t> listed_reads =
            listed(chunk.integration.read_begin, chunk.integration.reads, u);
        const std::vector<std::uint32_t> listed_writes =
            listed(chunk.integration.write_begin, chunk.integration.writes, u);
        EXPECT_EQ(std::set<std::uint32_t>(listed_reads.begin(), listed_reads.end()), reads) << "span " << u;
        EXPECT_EQ(std::set<std::uint32_t>(listed_writes.begin(), listed_writes.end()), writes) << "span " << u;
      }
    }
  }
}

}  // namespace
}  // namespace triax
