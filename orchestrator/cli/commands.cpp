#include "orchestrator/cli/command.h"

namespace triax::cli {

const std::vector<Command>& commands() {
  static const std::vector<Command> all = {
      {"inspect", "print the static state of a packing file (stress, void ratio, contacts, Z, Zm)", inspect_command},
      {"study", "run a parameter study (run), show its nodes (status), export its database (export)", study_command},
      {"query", "run read-only SQL on a results database (table or --csv)", query_command},
      {"fit", "fit Mohr–Coulomb, c'(Γ), critical state lines over a study's results and store them", fit_command},
      {"calibrate", "the bond strength Γ reproducing a laboratory peak, from the stored c'(Γ)", calibrate_command},
      {"plot", "draw a study's figures (PNG and SVG) from its results database", plot_command},
      {"report", "write one self-contained HTML report of a study: figures, fits, cases, provenance", report_command},
      {"export", "write a prepared sample or a case's snapshot as LAMMPS data, CSV or VTK", export_command},
      {"run", "run one triaxial test from a case file and write its HDF5 output", run_command},
      {"bench", "time the engine on the reference scene (ns per particle-step)", bench_command},
      {"stability", "scan the time-step factor on the stiffest scene: where it blows up, where it drifts", stability_command},
      {"contact-curve", "drive one pair of spheres along a prescribed path through the contact law (CSV, plot)", contact_curve_command},
  };
  return all;
}

}  // namespace triax::cli
