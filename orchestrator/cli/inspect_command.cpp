// `triax inspect PACKING [--json]`: the static state of a packing, with Hertz forces from the
// overlaps (no tangential history).
#include <cmath>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/packing_io.h"
#include "engine/observables/observables.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/format/json_writer.h"

namespace triax::cli {

namespace {

const CommandLine kInspectLine{
    "usage: triax inspect PACKING [--json] [--young-modulus PA] [--poisson-ratio NU]\n"
    "  PACKING: a CSV (x,y,z,radius with '# cell Lx Ly Lz') or LAMMPS data file (atom_style sphere)\n",
    {"young-modulus", "poisson-ratio"},
    {"json"},
    1,
    1,
    "expected one packing file"};

}  // namespace

int inspect_command(const Arguments& args) {
  const std::optional<OptionReader> read = read_command_line(args, kInspectLine);
  if (!read) return 0;
  const OptionReader& options = *read;
  Material material;
  material.young_modulus = options.number("young-modulus", material.young_modulus);
  material.poisson_ratio = options.number("poisson-ratio", material.poisson_ratio);
  const Packing packing = read_packing(options.positionals()[0]);
  SimulationConfig config;
  config.time_step = 1.0;  // no step is taken
  config.skin = 1e-3 * min_radius(packing);
  const Simulation<HertzMindlin> scene(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.0, 0.0)},
                                       config);
  const Observables o = observe(scene, material);
  const auto& s = o.stress;
  // A result that is not a number is an error, never printed as one (nor as invalid JSON).
  for (const double value :
       {s(0, 0), s(0, 1), s(0, 2), s(1, 0), s(1, 1), s(1, 2), s(2, 0), s(2, 1), s(2, 2), o.mean_stress,
        o.deviator_stress, o.void_ratio, o.coordination, o.mechanical_coordination, o.unbalanced_force_ratio})
    if (!std::isfinite(value))
      throw std::runtime_error(
          fmt::format("{}: the static state is not finite (a stress of {}): overlaps or radii "
                      "beyond the range of double precision",
                      options.positionals()[0], value));
  if (options.flag("json")) {
    json::Writer out;
    out.begin_object()
        .field("particles", scene.size())
        .field("cell_edges_m", std::vector<double>{packing.cell_edges.x, packing.cell_edges.y, packing.cell_edges.z})
        .key("stress_pa")
        .begin_array();
    for (int a = 0; a < 3; ++a) out.value(std::vector<double>{s(a, 0), s(a, 1), s(a, 2)});
    out.end_array()
        .field("mean_stress_pa", o.mean_stress)
        .field("deviator_stress_pa", o.deviator_stress)
        .field("void_ratio", o.void_ratio)
        .field("contacts", o.contacts)
        .field("coordination", o.coordination)
        .field("mechanical_coordination", o.mechanical_coordination)
        .field("rattlers", o.particles_without_contact)
        .field("single_contact_particles", o.particles_with_one_contact)
        .field("unbalanced_force_ratio", o.unbalanced_force_ratio)
        .end_object();
    fmt::print("{}\n", out.text());
    return 0;
  }
  fmt::print("particles               {}\n", scene.size());
  fmt::print("cell edges              {:.6g} x {:.6g} x {:.6g} m\n", packing.cell_edges.x, packing.cell_edges.y,
             packing.cell_edges.z);
  fmt::print("stress (Pa, compression positive)\n");
  for (int a = 0; a < 3; ++a) fmt::print("    {:14.6e} {:14.6e} {:14.6e}\n", s(a, 0), s(a, 1), s(a, 2));
  fmt::print("mean stress p           {:.6g} Pa\n", o.mean_stress);
  fmt::print("deviator q (z axial)    {:.6g} Pa\n", o.deviator_stress);
  fmt::print("void ratio e            {:.6f}\n", o.void_ratio);
  fmt::print("contacts                {}\n", o.contacts);
  fmt::print("Z                       {:.4f}\n", o.coordination);
  fmt::print("Zm                      {:.4f}  (N0 = {}, N1 = {})\n", o.mechanical_coordination,
             o.particles_without_contact, o.particles_with_one_contact);
  fmt::print("unbalanced force ratio  {:.4g}\n", o.unbalanced_force_ratio);
  return 0;
}

}  // namespace triax::cli
