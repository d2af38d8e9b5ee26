// `triax stability`: where the time-step factor c (Δt = c·Δt_R, docs/model.md#time-step) stops being stable
// and where it stops being accurate, on the stiffest scene of the model's range: a small sample
// prepared by the protocol (docs/model.md#protocol) to a high confining pressure with strong bonds.
//
// From the prepared state, for each factor c:
//   - shear: the protocol's own physics (damping, friction, the shear servo) over a short axial
//     strain; stable unless the engine's blow-up watch fires (docs/stability.md); accuracy is the
//     largest deviation of σz (and of q, relative to σc) from the run at the smallest factor, at the
//     same axial strains;
//   - energy: the same packing made frictionless and unbonded, released at rest in a fixed cell
//     without damping: it rearranges, turning elastic energy into motion; accuracy is the largest
//     excursion of kinetic + Hertz elastic energy relative to the largest kinetic energy.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/checkpoint_file.h"
#include "engine/io/checkpoint_state.h"
#include "engine/observables/observables.h"
#include "engine/protocol/fidelity_presets.h"
#include "engine/protocol/servo.h"
#include "engine/protocol/triaxial_run.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/study/case_file.h"

namespace triax::cli {
namespace {

struct ScanOptions {
  std::int64_t particles = 300;
  double confining_pressure = 10e6;  ///< σc, Pa
  double bond_strength = 100.0;      ///< Γ, J/m²
  std::uint64_t seed = 1;
  DensityClass density = DensityClass::medium_dense;
  double prepared_strain = 0.2;     ///< axial strain of the shear the prepared state has behind it
  double preparation_factor = 0.2;  ///< c of the preparation
  std::vector<double> factors;      ///< c to scan, ascending; the first is the reference
  double strain = 0.01;             ///< axial strain of each shear probe
  double strain_rate = 1e-4;        ///< 1/s
  double energy_time = 100.0;       ///< length of the oscillation, in Rayleigh times
  int threads = 1;
};

/// Integral time of the servo in steps, as the protocol's (engine/protocol/stage_plan.cpp).
constexpr double kIntegralSteps = 200.0;
constexpr int kStrainPoints = 10;

CaseDescription stiff_case(const ScanOptions& o) {
  CaseDescription d;
  d.name = "stability";
  d.fidelity = fidelity_preset("draft");
  d.fidelity.particle_count = o.particles;
  d.fidelity.time_step_factor = o.preparation_factor;
  d.fidelity.shear_strain_rate = o.strain_rate;
  // The largest overlaps (stiffest contacts) of a test come in the shear, not at its start.
  d.fidelity.final_axial_strain = o.prepared_strain;
  d.density = o.density;
  d.generation_friction = default_generation_friction(o.density);
  d.bond_strength = o.bond_strength;
  d.confining_pressure = o.confining_pressure;
  d.seed = o.seed;
  return d;
}

template <class Law>
Law make_law(const CaseDescription& d, double friction, double damping) {
  if constexpr (std::is_same_v<Law, BondedHertzMindlin>) {
    return BondedHertzMindlin{BondedHertzMindlin::Params::from(d.material, friction, damping, d.bond_strength)};
  } else {
    return HertzMindlin{HertzMindlin::Params::from(d.material, friction, damping)};
  }
}

template <class Law>
double largest_overlap_ratio(const Simulation<Law>& sim) {
  double worst = 0.0;
  sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3&, double overlap, const auto&) {
    worst = std::max(worst, overlap / (sim.radius(i) + sim.radius(j)));
  });
  return worst;
}

template <class Law>
double largest_step_ratio(const Simulation<Law>& sim) {
  double worst = 0.0;
  for (std::size_t i = 0; i < sim.size(); ++i)
    worst = std::max(worst, norm(sim.velocity(i)) * sim.time_step() / sim.radius(i));
  return worst;
}

struct Watch {
  double overlap_ratio = 0.0;  ///< largest α/(Ri+Rj) seen
  double step_ratio = 0.0;     ///< largest |v′|Δt/R seen
  template <class Law>
  void look(const Simulation<Law>& sim) {
    overlap_ratio = std::max(overlap_ratio, largest_overlap_ratio(sim));
    step_ratio = std::max(step_ratio, largest_step_ratio(sim));
  }
};

struct ShearProbe {
  std::optional<std::string> blow_up;  ///< the diagnostic, when the run blew up
  std::int64_t steps = 0;
  Watch watch;
  std::vector<double> axial_stress;  ///< σz at strains k·strain/kStrainPoints, Pa
  std::vector<double> deviator;      ///< q at the same strains, Pa
  double lateral_error = 0.0;        ///< largest |σx,y − σc|/σc over the second half
};

/// The protocol's shear (docs/model.md#protocol, shear) from `state` with Δt = c·Δt_R.
template <class Law>
ShearProbe shear_probe(const SimulationState<typename Law::History>& state, const CaseDescription& d,
                       const ScanOptions& o, double factor) {
  SimulationConfig config;
  config.time_step = factor * d.material.rayleigh_time(0.5 * d.psd.min_diameter());
  config.skin = d.neighbour_skin();
  config.threads = o.threads;
  Simulation<Law> sim(state, make_law<Law>(d, d.shear_friction, d.damping_beta()), config);
  ServoSettings settings;
  settings.max_strain_rate =
      std::max(strain_rate_for_inertial_number(d.fidelity.preparation_inertial_number, d.confining_pressure,
                                               d.material.density, d.psd.mean_diameter()),
               10.0 * o.strain_rate);
  settings.integral_time = kIntegralSteps * config.time_step;
  CellServo servo({AxisControl::stress(d.confining_pressure), AxisControl::stress(d.confining_pressure),
                   AxisControl::strain_rate(o.strain_rate)},
                  settings);
  const Vec3 rates = sim.cell().true_strain_rates();
  sim.set_true_strain_rates({rates.x, rates.y, o.strain_rate});
  const double axial_edge = sim.cell().edges().z;
  ShearProbe out;
  try {
    int next_point = 1;
    while (next_point <= kStrainPoints) {
      sim.step();
      sim.set_true_strain_rates(servo.update(sim.contact_stress(), sim.affine_stiffness(), config.time_step));
      if constexpr (Simulation<Law>::kCanBreak) sim.take_breaks();
      ++out.steps;
      if (out.steps % 20 == 0) out.watch.look(sim);
      const double strain = -std::log(sim.cell().edges().z / axial_edge);
      const Vec3& stress = sim.contact_stress();
      if (strain >= 0.5 * o.strain)
        for (int k = 0; k < 2; ++k)
          out.lateral_error =
              std::max(out.lateral_error, std::abs(stress[k] - d.confining_pressure) / d.confining_pressure);
      if (strain >= o.strain * next_point / kStrainPoints) {
        out.axial_stress.push_back(stress.z);
        out.deviator.push_back(stress.z - 0.5 * (stress.x + stress.y));
        ++next_point;
      }
    }
  } catch (const NumericalBlowUp& e) {
    out.blow_up = e.what();
  }
  return out;
}

/// Kinetic + elastic energy of a frictionless, undamped Hertz scene, J, from the geometry:
/// (8/15) E* sqrt(R*) α^(5/2) per touching pair (docs/model.md eq. hertz-force integrated). Velocities are
/// brought to the positions' time with the forces there: v_n = v_{n−½} + F(x_n) Δt/(2m).
double total_energy(const Simulation<HertzMindlin>& sim, const Material& material) {
  const std::size_t n = sim.size();
  std::vector<Vec3> force(n);
  const double modulus = material.effective_modulus();
  double potential = 0.0;
  sim.for_each_pair([&](std::size_t i, std::uint32_t j, std::uint32_t, const Vec3& l, double overlap, const auto&) {
    if (!(overlap > 0.0)) return;
    const double effective = effective_radius(sim.radius(i), sim.radius(j));
    potential += 8.0 / 15.0 * modulus * std::sqrt(effective) * std::pow(overlap, 2.5);
    const Vec3 on_j = l * (4.0 / 3.0 * modulus * std::sqrt(effective) * std::pow(overlap, 1.5) / norm(l));
    force[j] += on_j;
    force[i] -= on_j;
  });
  double kinetic = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 v = sim.velocity(i) + force[i] * (0.5 * sim.time_step() / sim.mass(i));
    kinetic += 0.5 * sim.mass(i) * norm2(v);
  }
  return kinetic + potential;
}

/// The prepared packing as a frictionless, unbonded Hertz scene at rest (a bond that breaks
/// releases its energy: only a law without breaks shows the integrator's own energy error).
template <class History>
SimulationState<HertzMindlin::History> frictionless_at_rest(const SimulationState<History>& prepared) {
  SimulationState<HertzMindlin::History> state;
  state.cell_edges = prepared.cell_edges;
  state.reference_edges = prepared.reference_edges;
  state.step_count = prepared.step_count;
  state.rebuild_count = prepared.rebuild_count;
  state.list_range = prepared.list_range;
  state.scaled_position = prepared.scaled_position;
  state.radius = prepared.radius;
  state.mass = prepared.mass;
  state.velocity.assign(prepared.velocity.size(), Vec3{});
  state.force = prepared.force;
  state.original_index = prepared.original_index;
  state.reference_position = prepared.reference_position;
  state.row_begin = prepared.row_begin;
  state.second = prepared.second;
  state.shift = prepared.shift;
  state.history.assign(prepared.history.size(), HertzMindlin::History{});
  return state;  // true strain rates and D zero: a fixed cell
}

struct EnergyProbe {
  std::optional<std::string> blow_up;
  double worst_error = 0.0;   ///< largest |E(t) − E(0)|, J
  double most_kinetic = 0.0;  ///< largest kinetic energy of the run, J
  std::int64_t steps = 0;
};

/// Released at a fixed cell without friction, the packing at σc rearranges and turns part of its
/// elastic energy into motion; with no damping the total must stay constant. Over `energy_time`
/// Rayleigh times (the same physical time for every c).
EnergyProbe energy_probe(const SimulationState<HertzMindlin::History>& state, const CaseDescription& d,
                         const ScanOptions& o, double factor) {
  SimulationConfig config;
  config.time_step = factor * d.material.rayleigh_time(0.5 * d.psd.min_diameter());
  config.skin = d.neighbour_skin();
  config.threads = o.threads;
  Simulation<HertzMindlin> sim(state, make_law<HertzMindlin>(d, 0.0, 0.0), config);
  sim.rebuild();  // without the bonds' reach
  EnergyProbe out;
  const auto steps = static_cast<std::int64_t>(std::ceil(o.energy_time / factor));
  const std::int64_t every = std::max<std::int64_t>(1, steps / 200);
  try {
    sim.run(1);  // v_{½} exists from here: E(0) is taken at step 1
    const double initial = total_energy(sim, d.material);
    for (out.steps = 1; out.steps < steps; out.steps += every) {
      sim.run(every);
      out.worst_error = std::max(out.worst_error, std::abs(total_energy(sim, d.material) - initial));
      out.most_kinetic = std::max(out.most_kinetic, observe(sim, d.material).kinetic_energy);
    }
  } catch (const NumericalBlowUp& e) {
    out.blow_up = e.what();
  }
  return out;
}

std::vector<double> parse_factors(const std::string& text) {
  std::vector<double> out;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    std::size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || !(value > 0.0))
      throw UsageError(fmt::format("--factors: '{}' is not a positive number (give e.g. 0.1,0.2,0.5)", item));
    out.push_back(value);
  }
  if (out.empty()) throw UsageError("--factors: give at least one factor");
  std::sort(out.begin(), out.end());
  return out;
}

template <class Law>
int scan(const SimulationState<typename Law::History>& prepared, const CaseDescription& d, const ScanOptions& o) {
  const double reference_factor = o.factors.front();
  fmt::print(
      "\nshear probe: Δεa = {:g} at {:g} 1/s under the shear servo (σx = σy = σc), damping and friction on;\n"
      "  drift = largest deviation from c = {:g} at {} equal strain steps\n",
      o.strain, o.strain_rate, reference_factor, kStrainPoints);
  fmt::print("{:>6} {:>8} {:>9} {:>11} {:>11} {:>10} {:>12} {:>10}  {}\n", "c", "steps", "Δt (s)", "max α/ΣR",
             "max v'Δt/R", "σz drift", "q drift/σc", "σx,y err", "outcome");
  std::vector<ShearProbe> probes;
  for (double c : o.factors) {
    probes.push_back(shear_probe<Law>(prepared, d, o, c));
    const ShearProbe& p = probes.back();
    const ShearProbe& ref = probes.front();
    double stress_drift = 0.0, q_drift = 0.0;
    if (!p.blow_up && !ref.blow_up) {
      for (std::size_t k = 0; k < p.axial_stress.size(); ++k) {
        stress_drift = std::max(stress_drift, std::abs(p.axial_stress[k] - ref.axial_stress[k]) / ref.axial_stress[k]);
        q_drift = std::max(q_drift, std::abs(p.deviator[k] - ref.deviator[k]) / d.confining_pressure);
      }
    }
    const double dt = c * d.material.rayleigh_time(0.5 * d.psd.min_diameter());
    if (p.blow_up)
      fmt::print("{:>6.3g} {:>8} {:>9.4g} {:>11.3g} {:>11.3g} {:>10} {:>12} {:>10}  BLOW-UP: {}\n", c, p.steps, dt,
                 p.watch.overlap_ratio, p.watch.step_ratio, "-", "-", "-", *p.blow_up);
    else
      fmt::print("{:>6.3g} {:>8} {:>9.4g} {:>11.3g} {:>11.3g} {:>9.3f}% {:>11.3f}% {:>9.3f}%  stable\n", c, p.steps, dt,
                 p.watch.overlap_ratio, p.watch.step_ratio, 100.0 * stress_drift, 100.0 * q_drift,
                 100.0 * p.lateral_error);
  }
  if (o.energy_time > 0.0) {
    const auto released = frictionless_at_rest(prepared);
    fmt::print(
        "\nenergy probe: the packing at σc made frictionless and unbonded, released at rest in a fixed cell\n"
        "  without damping for {:g} Rayleigh times; error = max |E(t) − E(0)| / max kinetic energy\n",
        o.energy_time);
    fmt::print("{:>6} {:>8} {:>12} {:>12}  {}\n", "c", "steps", "max KE (J)", "energy err", "outcome");
    for (double c : o.factors) {
      const EnergyProbe e = energy_probe(released, d, o, c);
      if (e.blow_up)
        fmt::print("{:>6.3g} {:>8} {:>12} {:>12}  BLOW-UP: {}\n", c, e.steps, "-", "-", *e.blow_up);
      else
        fmt::print("{:>6.3g} {:>8} {:>12.4g} {:>11.4g}%  stable\n", c, e.steps, e.most_kinetic,
                   100.0 * e.worst_error / e.most_kinetic);
    }
  }
  return 0;
}

}  // namespace

int stability_command(const Arguments& args) {
  static const CommandLine line{
      "usage: triax stability [--particles N] [--sigma PA] [--gamma J/M2] [--factors C1,C2,...] [--strain S]\n"
      "                       [--rate 1/S] [--energy-time RAYLEIGH_TIMES] [--threads T] [--seed S]\n"
      "                       [--density loose|medium_dense] [--prepared-strain S] [--preparation-factor C]\n"
      "  Scans the time-step factor c (Δt = c·Δt_R) on the stiffest scene: N spheres (default 300, medium dense)\n"
      "  prepared by the protocol to σc (default 10 MPa) with bonds of Γ (default 100 J/m²) and sheared at\n"
      "  --rate to --prepared-strain (default 0.2, where overlaps are largest). For each c: a shear probe\n"
      "  (the protocol's physics; blow-up or not, drift of σz and q from the smallest c) and an energy probe\n"
      "  (the packing frictionless and unbonded, released without damping in a fixed cell; energy error).\n"
      "  docs/stability.md.\n",
      {"particles", "sigma", "gamma", "seed", "factors", "strain", "rate", "energy-time", "threads",
       "preparation-factor", "density", "prepared-strain"}};
  const std::optional<OptionReader> read = read_command_line(args, line);
  if (!read) return 0;
  const OptionReader& options = *read;
  ScanOptions o;
  o.particles = options.integer("particles", o.particles);
  o.confining_pressure = options.number("sigma", o.confining_pressure);
  o.bond_strength = options.number("gamma", o.bond_strength);
  o.seed = static_cast<std::uint64_t>(options.integer("seed", static_cast<long long>(o.seed)));
  o.factors = parse_factors(options.value("factors").value_or("0.05,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0"));
  o.strain = options.number("strain", o.strain);
  o.strain_rate = options.number("rate", o.strain_rate);
  o.energy_time = options.number("energy-time", o.energy_time);
  o.threads = static_cast<int>(options.integer("threads", 1));
  o.preparation_factor = options.number("preparation-factor", o.preparation_factor);
  o.prepared_strain = options.number("prepared-strain", o.prepared_strain);
  if (const auto density = options.value("density")) {
    if (*density == "loose")
      o.density = DensityClass::loose;
    else if (*density == "medium_dense")
      o.density = DensityClass::medium_dense;
    else
      throw UsageError(fmt::format("--density must be loose or medium_dense, got '{}'", *density));
  }
  if (!(o.prepared_strain > 0.0)) throw UsageError("--prepared-strain must be > 0");
  if (o.particles < 1) throw UsageError("--particles must be at least 1");
  if (!(o.confining_pressure > 0.0)) throw UsageError("--sigma must be > 0 Pa");
  if (!(o.bond_strength >= 0.0)) throw UsageError("--gamma must be ≥ 0 J/m²");
  if (!(o.strain > 0.0)) throw UsageError("--strain must be > 0");
  if (!(o.strain_rate > 0.0)) throw UsageError("--rate must be > 0 1/s");
  if (o.threads < 1) throw UsageError("--threads must be at least 1");

  const CaseDescription d = stiff_case(o);
  const std::filesystem::path checkpoint =
      std::filesystem::temp_directory_path() / fmt::format("triax-stability-{}.checkpoint", getpid());
  RunOptions run;
  run.threads = o.threads;
  run.checkpoint_path = checkpoint;
  fmt::print(
      "preparing {} {} spheres to σc = {:g} Pa with Γ = {:g} J/m², sheared to εa = {:g} (protocol, draft "
      "knobs, c = {:g})...\n",
      o.particles, to_string(o.density), o.confining_pressure, o.bond_strength, o.prepared_strain,
      o.preparation_factor);
  std::fflush(stdout);
  std::vector<SeriesRow> rows;
  CaseSummary summary;
  try {
    summary = run_triaxial_test(d, run, &rows);
  } catch (...) {
    std::filesystem::remove(checkpoint);
    throw;
  }
  const CheckpointReader reader(checkpoint);
  std::filesystem::remove(checkpoint);
  const SeriesRow& last = rows.back();
  fmt::print(
      "prepared: {} steps, e = {:.4f}, p = {:.4g} Pa, q = {:.4g} Pa, contacts {}, bonds created {} / intact {}, "
      "Δt_R = {:.4g} s\n",
      summary.total_steps, last.void_ratio, last.mean_stress, last.deviator_stress, last.contacts,
      summary.bonds_created, last.bonds_intact, d.material.rayleigh_time(0.5 * d.psd.min_diameter()));
  if (o.bond_strength > 0.0)
    return scan<BondedHertzMindlin>(get_state<BondedHertzMindlin::History>(reader, "scene"), d, o);
  return scan<HertzMindlin>(get_state<HertzMindlin::History>(reader, "scene"), d, o);
}

}  // namespace triax::cli
