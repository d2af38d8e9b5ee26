#include "orchestrator/cli/command.h"

namespace triax::cli {

const std::vector<Command>& commands() {
  static const std::vector<Command> all = {
      {"study", "a parameter study: run, status, estimate, submit, merge, export (below)", study_command},
      {"query", "run read-only SQL on a results database (table or --csv)", query_command},
      {"fit", "fit Mohr–Coulomb, c'(Γ), critical state lines over a study's results and store them", fit_command},
      {"calibrate", "the bond strength Γ reproducing a laboratory peak, from the stored c'(Γ)", calibrate_command},
      {"plot",
       "draw a study's figures (PNG and SVG) from its results database, or one case's curves from its HDF5 file",
       plot_command},
      {"report", "write one self-contained HTML report of a study: figures, fits, cases, provenance", report_command},
      {"export", "write a prepared sample or a case's snapshot as LAMMPS data, CSV or VTK", export_command},
      {"run", "run one triaxial test from a case file and write its HDF5 output", run_command},
      {"inspect", "print the static state of a packing file (stress, void ratio, contacts, Z, Zm)", inspect_command},
      {"bench", "time the engine on the reference scene (ns per particle-step)", bench_command},
      {"stability", "scan the time-step factor on the stiffest scene: where it blows up, where it drifts",
       stability_command},
      {"contact-curve", "drive one pair of spheres along a prescribed path through the contact law (CSV, plot)",
       contact_curve_command},
  };
  return all;
}

const std::vector<Command>& study_commands() {
  static const std::vector<Command> all = {
      {"run", "run or continue a study on this machine (finished nodes are cache hits)", study_run},
      {"status", "a table of the study's nodes; for a cluster run also its jobs and their progress", study_status},
      {"estimate", "before running: each node's steps and core time, the wall time, the fidelity's error",
       study_estimate},
      {"submit", "run the study on a Slurm cluster as array jobs (--slurm; docs/cluster.md)", study_submit},
      {"merge", "fold the shards of finished cluster tasks into the study database (--fit: then fit)", study_merge},
      {"export", "every table of a results database as CSV", study_export},
      {"task", "one job of a cluster submission, as its batch script runs it", study_task},
  };
  return all;
}

}  // namespace triax::cli
