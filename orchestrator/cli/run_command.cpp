// `triax run CASE.toml [--out DIR]`: one triaxial test end to end, written to one HDF5 file.
#include <unistd.h>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "engine/protocol/triaxial_run.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/format/duration_text.h"
#include "orchestrator/scheduling/case_recording.h"
#include "orchestrator/study/case_file.h"

namespace triax::cli {
namespace {

const CommandLine kRunLine{
    "usage: triax run CASE.toml [--out DIR] [--threads N] [--checkpoint-interval STEPS] [--restart] [--quiet]\n"
    "  Runs one triaxial test (docs/model.md#protocol) and writes DIR/<name>.h5 (+ .xdmf), default DIR = results/.\n"
    "  The run checkpoints to DIR/<name>.checkpoint (every stage end and every STEPS steps, default\n"
    "  50000); run the same command again after an interruption and it continues where it stopped,\n"
    "  with the same bits. --restart discards an earlier run of the case. Case files: docs/case-file.md.\n",
    {"out", "threads", "checkpoint-interval"},
    {"overwrite", "restart", "quiet"},
    1,
    1,
    "expected one case file"};

}  // namespace

int run_command(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kRunLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  const std::filesystem::path case_path = options.positionals()[0];
  const CaseDescription d = read_case_file(case_path);
  const int threads = static_cast<int>(options.integer("threads", 1));
  if (threads < 1) throw UsageError("--threads must be at least 1");
  const std::filesystem::path out_dir = options.value("out") ? std::filesystem::path(*options.value("out")) : "results";
  std::filesystem::create_directories(out_dir);
  const std::string name = d.name.empty() ? case_path.stem().string() : d.name;
  const std::filesystem::path h5_path = out_dir / (name + ".h5");

  const std::filesystem::path checkpoint_path = out_dir / (name + ".checkpoint");
  const bool restart = options.flag("restart") || options.flag("overwrite");
  if (restart) std::filesystem::remove(checkpoint_path);
  if (!restart && !std::filesystem::exists(checkpoint_path) && std::filesystem::exists(h5_path))
    throw UsageError(
        fmt::format("{} exists from an earlier finished run; pass --restart to run the case again", h5_path.string()));
  bool resuming = false;  // a damaged checkpoint or file: the case starts again (and says why)
  CaseOutput output = open_case_output_to_continue(
      h5_path, checkpoint_path, d, {{"name", name}},
      [&](const std::string& why) { fmt::print(stderr, "{}: {}\n", name, why); }, resuming);

  const bool quiet = options.flag("quiet");
  const bool terminal = isatty(fileno(stderr)) != 0;
  const auto started = std::chrono::steady_clock::now();
  auto last_print = started - std::chrono::hours(1);
  RunOptions run;
  run.threads = threads;
  run.checkpoint_path = checkpoint_path;
  run.checkpoint_interval = options.integer("checkpoint-interval", 50000);
  // As the study runner does: the case's protocol.record_interval, 0 meaning every 1000 steps.
  run.hooks.record_interval = d.record_interval > 0 ? d.record_interval : 1000;
  run.resumed = [&](std::int64_t step, std::size_t) {
    if (!quiet) fmt::print(stderr, "continuing {} from its checkpoint at step {}\n", name, step);
  };
  record_into(output, d, run);
  run.hooks.warning = [&](const std::string& message) { fmt::print(stderr, "\nwarning: {}\n", message); };
  run.hooks.progress = [&](const Progress& p) {
    if (quiet || p.last_row == nullptr) return;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_print < std::chrono::milliseconds(terminal ? 250 : 10000)) return;
    last_print = now;
    const SeriesRow& r = *p.last_row;
    const double elapsed = std::chrono::duration<double>(now - started).count();
    const double rate = static_cast<double>(r.step) / std::max(elapsed, 1e-9);
    // The shear's length is known; a preparation stage ends at its steady state, at the latest at
    // its step budget: before the shear the ETA is an upper bound.
    const double shear_steps = d.fidelity.final_axial_strain / d.fidelity.shear_strain_rate / d.shear_time_step();
    std::string eta;
    if (p.stage == StageId::shear) {
      const double remaining =
          (p.final_axial_strain - p.axial_strain) / d.fidelity.shear_strain_rate / d.shear_time_step();
      eta = duration_text(remaining / std::max(rate, 1e-9));
    } else {
      const double budget =
          static_cast<double>(std::max<std::int64_t>(0, d.fidelity.first_compression_max_steps - p.stage_steps));
      eta = "≤ " + duration_text((budget + shear_steps) / std::max(rate, 1e-9));
    }
    fmt::print(stderr,
               "{}{:<26} εa {:6.3f}  q {:9.4g} Pa  p {:9.4g} Pa  e {:.4f}  bonds {:6}  {:8.0f} steps/s  ETA {}{}",
               terminal ? "\r" : "", stage_name(p.stage), r.axial_strain, r.deviator_stress, r.mean_stress,
               r.void_ratio, r.bonds_intact, rate, eta, terminal ? "\033[K" : "\n");
  };
  run.stage_started = [&](StageId stage) {
    if (!quiet && !terminal) fmt::print(stderr, "stage {}: {}\n", static_cast<int>(stage), stage_name(stage));
  };
  const CaseSummary s = run_triaxial_test(d, run);
  record_preparation(output, s.preparation);
  output.flush();
  output.close();
  std::filesystem::remove(checkpoint_path);  // the HDF5 file is complete
  if (!quiet && terminal) fmt::print(stderr, "\n");
  fmt::print("case {}  (Γ = {} J/m², σc = {} kPa, {})\n", name, d.bond_strength, d.confining_pressure / 1e3,
             to_string(d.density));
  fmt::print("  void ratio at start of shear  {:.4f}\n", s.void_ratio_start_of_shear);
  fmt::print("  bonds created / broken        {} / {}\n", s.bonds_created, s.bonds_broken);
  fmt::print("  preparation                   {}\n", describe(s.preparation));
  fmt::print("  peak q                        {:.6g} kPa at εa = {:.4f}\n", s.peak_deviator_stress / 1e3,
             s.peak_axial_strain);
  if (s.reached_final_strain)
    fmt::print(
        "  critical state (last 10%)     p' {:.6g} kPa, q {:.6g} kPa, e {:.4f}  (dq/dεa {:.3g} kPa, de/dεa {:.3g})\n",
        s.critical_mean_stress / 1e3, s.critical_deviator_stress / 1e3, s.critical_void_ratio, s.critical_q_slope / 1e3,
        s.critical_e_slope);
  else
    fmt::print(
        "  critical state                none: the shear stopped after its peak at εa = {:.4f} "
        "(fidelity.shear_stop = \"{}\", docs/early-stop.md)\n",
        s.shear_end_strain, to_string(d.fidelity.shear_stop));
  fmt::print("  steps {} ({} in the shear), wall time per stage (s):", s.total_steps, s.shear_steps);
  for (std::size_t k = 0; k < s.stage_seconds.size(); ++k) fmt::print(" {}={:.1f}", k + 1, s.stage_seconds[k]);
  fmt::print("\n  output {}\n", h5_path.string());
  return 0;
}

}  // namespace triax::cli
