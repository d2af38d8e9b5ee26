// `triax bench`: the reference scene under the peers' loading (bench/peers.sh): axial true strain
// rate 1e-4 1/s on z, fixed lateral edges, Δt = 0.015 s, μ = 0.3, Thornton rule on. `--tile K`
// runs K×K×K periodic copies of the scene (5206·K³ spheres) to show the cost per particle-step
// against N and the memory a large scene takes (docs/stability.md).
#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <thread>

#include <fmt/format.h>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/packing_io.h"
#include "engine/observables/observables.h"
#include "engine/protocol/case_description.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"

namespace triax::cli {
namespace {

std::filesystem::path default_scene() {
  for (const std::filesystem::path& candidate : {std::filesystem::path("bench/jammed-5206.csv"),
                                                 std::filesystem::path(TRIAX_SOURCE_DIR) / "bench/jammed-5206.csv"})
    if (std::filesystem::exists(candidate)) return candidate;
  throw UsageError(
      fmt::format("no --scene given and the reference scene bench/jammed-5206.csv is neither in the current "
                  "folder nor in the source tree ({})",
                  TRIAX_SOURCE_DIR));
}

/// K×K×K copies of `packing` side by side in a cell K times larger on every edge: the same
/// periodic medium, K³ times the spheres.
Packing tiled(const Packing& packing, int copies) {
  if (copies == 1) return packing;
  Packing out;
  const Vec3& edges = packing.cell_edges;
  out.cell_edges = edges * static_cast<double>(copies);
  const std::size_t n = packing.size();
  const std::size_t total = n * static_cast<std::size_t>(copies) * copies * copies;
  out.positions.reserve(total);
  out.radii.reserve(total);
  if (!packing.velocities.empty()) out.velocities.reserve(total);
  for (int a = 0; a < copies; ++a)
    for (int b = 0; b < copies; ++b)
      for (int c = 0; c < copies; ++c) {
        const Vec3 offset{a * edges.x, b * edges.y, c * edges.z};
        for (std::size_t i = 0; i < n; ++i) {
          out.positions.push_back(packing.positions[i] + offset);
          out.radii.push_back(packing.radii[i]);
          if (!packing.velocities.empty()) out.velocities.push_back(packing.velocities[i]);
        }
      }
  return out;
}

/// Peak resident set size of this process so far (VmHWM of /proc/self/status), bytes; none where
/// the file does not exist.
std::optional<double> peak_resident_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) != 0) continue;
    try {
      return std::stod(line.substr(6)) * 1024.0;  // "VmHWM:   123456 kB"
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return std::nullopt;
}

struct BenchResult {
  double ns_per_particle_step;
  Observables end;
  std::int64_t rebuilds;
};

const double kBeta = CaseDescription{}.damping_beta();  // s: the cases' damping (docs/model.md#damping)

template <class Law, Rotation R>
BenchResult time_steps(Simulation<Law, R>& scene, const Material& material, long long steps, std::size_t particles) {
  scene.set_true_strain_rates({0.0, 0.0, 1e-4});
  scene.run(std::min<long long>(200, steps / 10));  // warm-up
  const auto start = std::chrono::steady_clock::now();
  scene.run(steps);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {seconds / static_cast<double>(steps) / static_cast<double>(particles) * 1e9, observe(scene, material),
          scene.rebuild_count()};
}

/// The scene under the peers' loading; with Γ > 0 every touching pair is bonded first; its
/// spheres rotate with R = Rotation::free.
template <Rotation R>
BenchResult time_scene(const Packing& packing, const Material& material, long long steps, int threads, double time_step,
                       double skin, double candidate_skin, double gamma) {
  SimulationConfig config;
  config.time_step = time_step;
  config.skin = skin;
  config.candidate_skin = candidate_skin;
  config.threads = threads;
  Simulation<HertzMindlin, R> scene(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, kBeta)},
                                    config);
  if (gamma <= 0.0) return time_steps(scene, material, steps, packing.size());
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, 0.3, kBeta, gamma)};
  Simulation<BondedHertzMindlin, R> bonded(scene, law, [&](const HertzMindlin::History& h, double overlap, double r) {
    bool bonded_now = false;
    return BondedHertzMindlin::from_hertz(h, law, overlap, r, bonded_now);
  });
  return time_steps(bonded, material, steps, packing.size());
}

BenchResult time_scene(bool rotation, const Packing& packing, const Material& material, long long steps, int threads,
                       double time_step, double skin, double candidate_skin, double gamma) {
  return rotation
             ? time_scene<Rotation::free>(packing, material, steps, threads, time_step, skin, candidate_skin, gamma)
             : time_scene<Rotation::locked>(packing, material, steps, threads, time_step, skin, candidate_skin, gamma);
}

const CommandLine kBenchLine{
    "usage: triax bench [--scene FILE] [--steps N] [--threads T] [--time-step S] [--skin M]\n"
    "                   [--candidate-skin M] [--gamma J/M2] [--tile K] [--rotation]\n"
    "  Runs the scene (default: the reference jammed-5206 packing) under axial compression at a true\n"
    "  strain rate of 1e-4 1/s with fixed lateral edges, Hertz–Mindlin–Thornton, mu = 0.3, and prints\n"
    "  ns_per_particle_step for one thread and for T threads (default: all cores). The neighbour list\n"
    "  is the one `triax run` uses: skin 0.05 d_min of the scene, rebuilt from a candidate list of 4x\n"
    "  that skin (--skin, --candidate-skin; --candidate-skin 0 searches the bins at every rebuild;\n"
    "  the peers' input files use --skin 1.5e-5). --gamma bonds every touching pair first (the\n"
    "  modified JKR law). --tile K runs K×K×K periodic copies of the scene (K = 2: 41 648 spheres,\n"
    "  K = 3: 140 562 from the reference); the peak resident memory is printed. --rotation lets the\n"
    "  spheres rotate (docs/model.md#rotation).\n",
    {"scene", "steps", "threads", "time-step", "skin", "candidate-skin", "gamma", "tile"},
    {"rotation"}};

}  // namespace

int bench_command(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kBenchLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path scene_path =
      options.value("scene") ? std::filesystem::path(*options.value("scene")) : default_scene();
  const long long steps = options.integer("steps", 20000);
  const int threads = static_cast<int>(options.integer("threads", std::max(1u, std::thread::hardware_concurrency())));
  const double time_step = options.number("time-step", 0.015);
  const double gamma = options.number("gamma", 0.0);  // J/m²: bond every touching pair first
  if (gamma < 0.0) throw UsageError("--gamma must be ≥ 0 J/m²");
  if (steps < 1) throw UsageError("--steps must be at least 1");
  if (threads < 1) throw UsageError("--threads must be at least 1");
  const long long tile = options.integer("tile", 1);
  if (tile < 1 || tile > 16) throw UsageError("--tile must be in [1, 16] (K×K×K copies of the scene)");
  const Packing packing = tiled(read_packing(scene_path), static_cast<int>(tile));
  // m: as `triax run` sets them (engine/protocol/triaxial_run.cpp)
  const double skin = options.number("skin", kSkinPerMinDiameter * 2.0 * min_radius(packing));
  const double candidate_skin = options.number("candidate-skin", kCandidateSkinRatio * skin);
  if (!(skin > 0.0)) throw UsageError("--skin must be > 0 m");
  if (candidate_skin < 0.0) throw UsageError("--candidate-skin must be ≥ 0 m (0: no candidate list)");
  const bool rotation = options.flag("rotation");
  const Material material;
  const std::optional<double> resident_before = peak_resident_bytes();
  fmt::print("scene {}{} ({} particles), {} steps of {} s, skin {:.3g} m, candidate skin {:.3g} m{}\n",
             scene_path.filename().string(), tile > 1 ? fmt::format(" tiled {}×{}×{}", tile, tile, tile) : "",
             packing.size(), steps, time_step, skin, candidate_skin, rotation ? ", rotating" : "");
  const BenchResult one = time_scene(rotation, packing, material, steps, 1, time_step, skin, candidate_skin, gamma);
  fmt::print("threads 1 ns_per_particle_step {:.2f}\n", one.ns_per_particle_step);
  if (threads > 1) {
    const BenchResult all =
        time_scene(rotation, packing, material, steps, threads, time_step, skin, candidate_skin, gamma);
    fmt::print("threads {} ns_per_particle_step {:.2f}\n", threads, all.ns_per_particle_step);
    fmt::print("speed-up {:.2f}\n", one.ns_per_particle_step / all.ns_per_particle_step);
  }
  fmt::print("end state: p {:.6g} Pa, q {:.6g} Pa, contacts {}, Z {:.3f}, neighbour rebuilds {}\n", one.end.mean_stress,
             one.end.deviator_stress, one.end.contacts, one.end.coordination, one.rebuilds);
  // One scene lives at a time, so the peak is the largest scene plus what was there before it.
  if (const std::optional<double> peak = peak_resident_bytes(); peak && resident_before)
    fmt::print(
        "peak resident memory (VmHWM) {:.1f} MiB; {:.1f} MiB before the scene was built: {:.0f} bytes per particle\n",
        *peak / 1048576.0, *resident_before / 1048576.0,
        (*peak - *resident_before) / static_cast<double>(packing.size()));
  return 0;
}

}  // namespace triax::cli
