// `triax bench`: the reference scene under the peers' loading (bench/peers.sh): axial true strain
// rate 1e-4 1/s on z, fixed lateral edges, Δt = 0.015 s, μ = 0.3, Thornton rule on.
#include <chrono>
#include <filesystem>
#include <thread>

#include <fmt/format.h>

#include "engine/contact/hertz_mindlin.h"
#include "engine/contact/jkr_bond.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/packing_io.h"
#include "engine/observables/observables.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"

namespace triax::cli {
namespace {

std::filesystem::path default_scene() {
  for (const std::filesystem::path& candidate :
       {std::filesystem::path("../shared/bench/jammed-5206.csv"),
        std::filesystem::path(TRIAX_SOURCE_DIR) / "../shared/bench/jammed-5206.csv"})
    if (std::filesystem::exists(candidate)) return candidate;
  throw UsageError("no --scene given and the reference scene ../shared/bench/jammed-5206.csv is not there");
}

struct BenchResult {
  double ns_per_particle_step;
  Observables end;
  std::int64_t rebuilds;
};

constexpr double kBeta = 0.05 / (2 * 3.141592653589793 * 0.5);  // MODEL.md §3.3

template <class Law>
BenchResult time_steps(Simulation<Law>& scene, const Material& material, long long steps, std::size_t particles) {
  scene.set_true_strain_rates({0.0, 0.0, 1e-4});
  scene.run(std::min<long long>(200, steps / 10));  // warm-up
  const auto start = std::chrono::steady_clock::now();
  scene.run(steps);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {seconds / static_cast<double>(steps) / static_cast<double>(particles) * 1e9, observe(scene, material),
          scene.rebuild_count()};
}

/// The scene under the peers' loading; with Γ > 0 every touching pair is bonded first.
BenchResult time_scene(const Packing& packing, const Material& material, long long steps, int threads,
                       double time_step, double skin, double gamma) {
  SimulationConfig config;
  config.time_step = time_step;
  config.skin = skin;
  config.threads = threads;
  Simulation<HertzMindlin> scene(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.3, kBeta)},
                                 config);
  if (gamma <= 0.0) return time_steps(scene, material, steps, packing.size());
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, 0.3, kBeta, gamma)};
  Simulation<BondedHertzMindlin> bonded(scene, law, [&](const HertzMindlin::History& h, double overlap, double r) {
    bool bonded_now = false;
    return BondedHertzMindlin::from_hertz(h, law, overlap, r, bonded_now);
  });
  return time_steps(bonded, material, steps, packing.size());
}

}  // namespace

int bench_command(const Arguments& args) {
  const OptionReader options(args, {"scene", "steps", "threads", "time-step", "skin", "gamma"}, {"help"});
  if (options.flag("help")) {
    fmt::print("usage: triax bench [--scene FILE] [--steps N] [--threads T] [--time-step S] [--skin M] [--gamma J/M2]\n"
               "  Runs the scene (default: the reference jammed-5206 packing) under axial compression at a true\n"
               "  strain rate of 1e-4 1/s with fixed lateral edges, Hertz–Mindlin–Thornton, mu = 0.3, and prints\n"
               "  ns_per_particle_step for one thread and for T threads (default: all cores). --gamma bonds every\n"
               "  touching pair first (the modified JKR law).\n");
    return 0;
  }
  const std::filesystem::path scene_path = options.value("scene") ? std::filesystem::path(*options.value("scene")) : default_scene();
  const long long steps = options.integer("steps", 20000);
  const int threads = static_cast<int>(options.integer("threads", std::max(1u, std::thread::hardware_concurrency())));
  const double time_step = options.number("time-step", 0.015);
  const double skin = options.number("skin", 1.5e-5);  // m, as the peers' `neighbor 1.5e-5 bin`
  const double gamma = options.number("gamma", 0.0);   // J/m²: bond every touching pair first
  if (gamma < 0.0) throw UsageError("--gamma must be ≥ 0 J/m²");
  if (steps < 1) throw UsageError("--steps must be at least 1");
  if (threads < 1) throw UsageError("--threads must be at least 1");
  const Packing packing = read_packing(scene_path);
  const Material material;
  fmt::print("scene {} ({} particles), {} steps of {} s\n", scene_path.filename().string(), packing.size(), steps,
             time_step);
  const BenchResult one = time_scene(packing, material, steps, 1, time_step, skin, gamma);
  fmt::print("threads 1 ns_per_particle_step {:.2f}\n", one.ns_per_particle_step);
  if (threads > 1) {
    const BenchResult all = time_scene(packing, material, steps, threads, time_step, skin, gamma);
    fmt::print("threads {} ns_per_particle_step {:.2f}\n", threads, all.ns_per_particle_step);
    fmt::print("speed-up {:.2f}\n", one.ns_per_particle_step / all.ns_per_particle_step);
  }
  fmt::print("end state: p {:.6g} Pa, q {:.6g} Pa, contacts {}, Z {:.3f}, neighbour rebuilds {}\n", one.end.mean_stress,
             one.end.deviator_stress, one.end.contacts, one.end.coordination, one.rebuilds);
  return 0;
}

}  // namespace triax::cli
