// Google Benchmark micro-benchmarks of the engine's hot paths, on the reference scene of the peers'
// benchmark (bench/jammed-5206.csv of the source tree; a loose random packing of the
// reference PSD where it is absent). `triax bench` times the whole scene against the peers; these
// isolate one part each, for profiling and for before/after comparisons:
//   build/release/tests/benchmarks/triax_benchmarks --benchmark_repetitions=5
#include <benchmark/benchmark.h>

#include <filesystem>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/packing_io.h"
#include "engine/protocol/case_description.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

const double kBeta = CaseDescription{}.damping_beta();  // s: the cases' damping (docs/model.md#damping)

Packing scene() {
  const std::filesystem::path reference = std::filesystem::path(TRIAX_SOURCE_DIR) / "bench/jammed-5206.csv";
  if (std::filesystem::exists(reference)) return read_packing(reference);
  return test::random_packing(test::psd_radii(5206), 0.45, 7, false);
}

/// Whole steps (pairs, integration, rebuilds) under axial compression; items are particle-steps.
/// Arguments: threads, candidate list on (1) or off (0).
void BM_Step(benchmark::State& state) {
  const Packing packing = scene();
  const Material material;
  SimulationConfig config;
  config.time_step = 0.015;  // s, as the peers' input files
  config.skin = kSkinPerMinDiameter * 2.0 * min_radius(packing);
  config.candidate_skin = state.range(1) != 0 ? kCandidateSkinRatio * config.skin : 0.0;
  config.threads = static_cast<int>(state.range(0));
  Simulation<HertzMindlin> sim(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, kBeta)},
                               config);
  sim.set_true_strain_rates({0.0, 0.0, 1e-4});  // 1/s
  sim.run(100);                                 // warm-up: list, histories and caches settled
  constexpr int kSteps = 100;
  for (auto _ : state) sim.run(kSteps);
  state.SetItemsProcessed(state.iterations() * kSteps * static_cast<std::int64_t>(packing.size()));
  state.counters["rebuilds"] = static_cast<double>(sim.rebuild_count());
}
BENCHMARK(BM_Step)
    ->Args({1, 1})
    ->Args({1, 0})
    ->Args({2, 1})
    ->Args({2, 0})
    ->ArgNames({"threads", "candidates"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// One neighbour-list build from the bins (candidate list off, or the candidate list's own build).
void BM_ListFromBins(benchmark::State& state) {
  const Packing packing = scene();
  const std::vector<Vec3> scaled = test::scaled_positions(packing);
  VerletList list;
  for (auto _ : state) {
    list.build(scaled, packing.radii, packing.cell_edges, kSkinPerMinDiameter * 2.0 * min_radius(packing));
    benchmark::DoNotOptimize(list.pair_count());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(packing.size()));
}
BENCHMARK(BM_ListFromBins)->Unit(benchmark::kMicrosecond);

/// The same list searched among a candidate list of 4× the skin (the usual rebuild).
void BM_ListFromCandidates(benchmark::State& state) {
  const Packing packing = scene();
  const std::vector<Vec3> scaled = test::scaled_positions(packing);
  const double skin = kSkinPerMinDiameter * 2.0 * min_radius(packing);
  VerletList candidates, list;
  candidates.build(scaled, packing.radii, packing.cell_edges, kCandidateSkinRatio * skin);
  for (auto _ : state) {
    list.build_from(candidates, scaled, packing.radii, packing.cell_edges, skin);
    benchmark::DoNotOptimize(list.pair_count());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(packing.size()));
}
BENCHMARK(BM_ListFromCandidates)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace triax

BENCHMARK_MAIN();
