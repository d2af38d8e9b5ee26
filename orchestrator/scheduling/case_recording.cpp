#include "orchestrator/scheduling/case_recording.h"

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "engine/io/checkpoint_file.h"

namespace triax {
namespace {

const std::vector<SeriesColumn>& series_columns() {
  static const std::vector<SeriesColumn> columns = {{"axial_strain", ""},
                                                    {"volumetric_strain", ""},
                                                    {"sigma_x", "Pa"},
                                                    {"sigma_y", "Pa"},
                                                    {"sigma_z", "Pa"},
                                                    {"p", "Pa"},
                                                    {"q", "Pa"},
                                                    {"void_ratio", ""},
                                                    {"bonds_intact", ""},
                                                    {"bonded_contacts", ""},
                                                    {"contacts", ""},
                                                    {"Z", ""},
                                                    {"Zm", ""},
                                                    {"inertial_number", ""},
                                                    {"kinetic_energy", "J"},
                                                    {"unbalanced_force_ratio", ""},
                                                    {"cell_x", "m"},
                                                    {"cell_y", "m"},
                                                    {"cell_z", "m"}};
  return columns;
}

}  // namespace

std::string case_author() {
  const char* set = std::getenv(kAuthorVariable);
  if (!set) return "unknown";
  const std::string author = set;
  const bool blank = author.find_first_not_of(" \t") == std::string::npos;
  const bool control = std::any_of(author.begin(), author.end(), [](char c) {
    const auto byte = static_cast<unsigned char>(c);
    return byte < 0x20 || byte == 0x7f;
  });
  if (blank || control || author.size() > kAuthorMaxBytes)
    throw std::invalid_argument(fmt::format(
        "{} = \"{}\": the author of the case files (/h5md/author) must be 1 to {} bytes of text, not "
        "blank, without control characters (e.g. {}=\"Ada Lovelace <ada@example.org>\"); unset it for "
        "\"unknown\"",
        kAuthorVariable, blank || control ? "…" : author.substr(0, 40) + "…", kAuthorMaxBytes, kAuthorVariable));
  return author;
}

CaseOutput open_case_output(const std::filesystem::path& path, bool resuming, const CaseDescription& d,
                            const std::vector<std::pair<std::string, std::string>>& extra) {
  CaseOutputOptions options;
  options.creator_version = TRIAX_VERSION;
  options.author = case_author();
  options.overwrite = true;
  CaseOutput output = resuming ? CaseOutput::open_for_append(path) : CaseOutput::create(path, options);
  if (!resuming) {
    write_canonical_parameters(output, d.case_canonical_text());  // typed, with units; the PSD as arrays
    output.set_parameter("fidelity", d.fidelity.preset);
    for (const auto& [key, value] : extra) output.set_parameter(key, value);
  }
  output.series().declare(series_columns());
  return output;
}

std::string checkpoint_damage(const std::filesystem::path& checkpoint) {
  try {
    const CheckpointReader verified(checkpoint);  // magic, version, size and CRC
    return {};
  } catch (const CheckpointError& e) {
    return e.what();
  }
}

CaseOutput open_case_output_to_continue(const std::filesystem::path& path, const std::filesystem::path& checkpoint,
                                        const CaseDescription& description,
                                        const std::vector<std::pair<std::string, std::string>>& extra,
                                        const std::function<void(const std::string& why)>& say, bool& continuing) {
  std::error_code ignored;
  std::filesystem::remove(checkpoint.string() + ".tmp", ignored);
  const auto start_again = [&](const std::string& why) {
    say(fmt::format("{}; starting it again from its preparation", why));
    std::filesystem::remove(checkpoint);
  };
  continuing = false;
  bool resuming = std::filesystem::exists(checkpoint) && std::filesystem::exists(path);
  if (!resuming) std::filesystem::remove(checkpoint);
  if (resuming) {
    if (const std::string damage = checkpoint_damage(checkpoint); !damage.empty()) {
      start_again(fmt::format("its checkpoint cannot be continued from ({})", damage));
      resuming = false;
    }
  }
  if (resuming) {
    try {
      CaseOutput output = open_case_output(path, true, description, extra);
      continuing = true;
      return output;
    } catch (const OutputFileError& e) {
      start_again(fmt::format("its output file cannot be continued ({})", e.what()));
    }
  }
  return open_case_output(path, false, description, extra);
}

void record_preparation(CaseOutput& output, const PreparationResult& r) {
  output.set_parameter("preparation.void_ratio", r.void_ratio);
  output.set_parameter("preparation.contacts", r.contacts);
  output.set_parameter("preparation.generation_friction", r.generation_friction);
  output.set_parameter("preparation.gas_velocity", r.gas_velocity);
  output.set_parameter("preparation.trim_friction", r.trim_friction);
  output.set_parameter("preparation.steps", r.steps);
  output.set_parameter("preparation.trim_steps", r.trim_steps);
}

void record_into(CaseOutput& output, const CaseDescription& d, RunOptions& run) {
  // The run hands each row's cell just before the row.
  auto cell = std::make_shared<Vec3>();
  run.hooks.record_cell = [cell](const Vec3& edges) { *cell = edges; };
  run.hooks.record = [&output, cell](const SeriesRow& r) {
    output.series().append(
        r.step, r.time, stage_name(static_cast<StageId>(r.stage)),
        {r.axial_strain, r.volumetric_strain, r.sigma_x, r.sigma_y, r.sigma_z, r.mean_stress, r.deviator_stress,
         r.void_ratio, static_cast<double>(r.bonds_intact), static_cast<double>(r.bonded_contacts),
         static_cast<double>(r.contacts), r.coordination, r.mechanical_coordination, r.inertial_number,
         r.kinetic_energy, r.unbalanced_force_ratio, cell->x, cell->y, cell->z});
  };
  run.hooks.bond_break = [&output](const BondBreak& b) { output.append_break(b); };
  run.hooks.snapshot_strains = d.snapshot_strains;
  run.hooks.snapshot = [&output](const Packing& packing, const ContactNetwork& network, std::int64_t step,
                                 double time) { output.append_snapshot(step, time, packing, &network); };
  // Every row through a checkpoint's step is in the file before the checkpoint: a run killed
  // right after it continues from a file that lacks nothing before the checkpoint.
  run.before_checkpoint = [&output, user = run.before_checkpoint] {
    output.flush();
    if (user) user();
  };
  run.resumed = [&output, user = run.resumed](std::int64_t step, std::size_t rows_at_step) {
    output.truncate_after(step, rows_at_step);  // rows written after the checkpoint are recomputed
    if (user) user(step, rows_at_step);
  };
}

}  // namespace triax
