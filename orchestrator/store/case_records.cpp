#include "orchestrator/store/case_records.h"
#include "engine/protocol/canonical_text.h"

#include "orchestrator/format/json_writer.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>

#include "engine/io/case_output.h"

#ifndef TRIAX_VERSION
#define TRIAX_VERSION "unknown"
#endif
#ifndef TRIAX_BUILD_TYPE
#define TRIAX_BUILD_TYPE "unknown"
#endif

namespace triax {
namespace {

std::string host_name() {
  std::array<char, 256> name{};
  if (gethostname(name.data(), name.size() - 1) != 0) return "unknown";
  return name.data();
}

std::vector<const SeriesRow*> shear_rows(std::span<const SeriesRow> rows) {
  std::vector<const SeriesRow*> shear;
  for (const SeriesRow& row : rows)
    if (row.stage == static_cast<int>(StageId::shear)) shear.push_back(&row);
  return shear;
}

/// Index of max q, the first one on a tie (as summarize_shear picks the peak).
std::size_t peak_index(const std::vector<const SeriesRow*>& shear) {
  std::size_t peak = 0;
  for (std::size_t k = 1; k < shear.size(); ++k)
    if (shear[k]->deviator_stress > shear[peak]->deviator_stress) peak = k;
  return peak;
}

}  // namespace

CaseRecord make_case_record(const CaseDescription& description) {
  CaseRecord record;
  record.density = to_string(description.density);
  record.confining_pressure_pa = description.confining_pressure;
  record.bond_strength_j_m2 = description.bond_strength;
  record.seed = description.seed;
  record.particle_count = description.fidelity.particle_count;
  record.fidelity = description.fidelity.preset;
  record.shear_strain_rate = description.fidelity.shear_strain_rate;
  record.code_version = fmt::format("{} ({})", TRIAX_VERSION, kModelVersion);
  record.build_type = TRIAX_BUILD_TYPE;
  record.host = host_name();
  return record;
}

SummaryRecord make_summary_record(const CaseSummary& summary, std::span<const SeriesRow> rows) {
  SummaryRecord record;
  record.void_ratio_start_of_shear = summary.void_ratio_start_of_shear;
  record.bonds_created = summary.bonds_created;
  record.bonds_broken = summary.bonds_broken;
  record.peak_q_pa = summary.peak_deviator_stress;
  record.peak_p_pa = summary.peak_mean_stress;
  record.peak_axial_strain = summary.peak_axial_strain;
  record.critical_p_pa = summary.critical_mean_stress;
  record.critical_q_pa = summary.critical_deviator_stress;
  record.critical_void_ratio = summary.critical_void_ratio;
  record.critical_q_slope_pa = summary.critical_q_slope;
  record.critical_e_slope = summary.critical_e_slope;
  record.total_steps = summary.total_steps;
  record.stage_seconds = summary.stage_seconds;
  record.preparation = summary.preparation;
  const std::vector<const SeriesRow*> shear = shear_rows(rows);
  if (!shear.empty()) {
    const SeriesRow& peak = *shear[peak_index(shear)];
    record.peak_sigma3_pa = 0.5 * (peak.sigma_x + peak.sigma_y);
    record.bonds_broken_before_peak = shear.front()->bonds_intact - peak.bonds_intact;
    record.bonds_broken_after_peak = peak.bonds_intact - shear.back()->bonds_intact;
  }
  record.peak_sigma1_pa = record.peak_sigma3_pa + record.peak_q_pa;  // docs/model.md#analysis
  return record;
}

namespace {

/// `value` as a number when it is one (finite, the whole text), else as a string.
void write_value(json::Writer& out, const std::string& value) {
  char* end = nullptr;
  const double number = std::strtod(value.c_str(), &end);
  const bool numeric = !value.empty() && end == value.c_str() + value.size() && std::isfinite(number);
  if (numeric)
    out.value(number);
  else
    out.value(value);
}

}  // namespace

std::string node_parameters_json(const std::string& canonical_text) {
  std::vector<std::pair<std::string, std::string>> parameters;
  std::vector<double> diameters, counts;
  for (const auto& [key, value] : canonical_entries(canonical_text)) {
    if (key == "psd") {  // psd=diameter:count, one line per class
      const std::size_t colon = value.find(':');
      diameters.push_back(std::strtod(value.substr(0, colon).c_str(), nullptr));
      counts.push_back(colon == std::string::npos ? 0.0 : std::strtod(value.substr(colon + 1).c_str(), nullptr));
      continue;
    }
    parameters.emplace_back(key, value);
  }
  json::Writer out;
  out.begin_object().field("canonical", canonical_text).key("parameters").begin_object();
  for (const auto& [key, value] : parameters) write_value(out.key(key), value);
  if (!diameters.empty()) out.field("psd_diameter", diameters).field("psd_count", counts);
  out.end_object().key("units").begin_object();
  for (const auto& [key, value] : parameters)
    if (const std::string unit = canonical_parameter_unit(key); !unit.empty()) out.field(key, unit);
  if (!diameters.empty()) out.field("psd_diameter", "m");
  return out.end_object().end_object().text();
}

CaseWarningRecord run_warning_record(const std::string& key, const std::string& message) {
  CaseWarningRecord record;
  record.key = key;
  record.message = message;
  const std::size_t colon = message.find(':');
  record.stage = colon == std::string::npos ? std::string() : message.substr(0, colon);
  record.affects = record.stage == stage_name(StageId::shear) ? "shear" : "preparation";
  record.rule = message.find("inertial number") != std::string::npos ? "quasi_static"
                : message.find("budget") != std::string::npos        ? "stage_budget"
                                                                     : "run_warning";
  return record;
}

std::vector<SeriesRow> downsample_shear_curve(std::span<const SeriesRow> rows, std::size_t max_rows) {
  if (max_rows < 3)
    throw std::invalid_argument(fmt::format(
        "downsample_shear_curve: max_rows = {}, but at least 3 are needed (first, peak and last row)", max_rows));
  const std::vector<const SeriesRow*> shear = shear_rows(rows);
  const std::size_t count = shear.size();
  std::vector<SeriesRow> kept;
  if (count <= max_rows) {
    for (const SeriesRow* row : shear) kept.push_back(*row);
    return kept;
  }
  // A uniform grid of max_rows − 1 strains from the first to the last row, each taking its
  // nearest row; the last slot is the peak's.
  const std::size_t grid_points = max_rows - 1;
  const double first_strain = shear.front()->axial_strain;
  const double strain_span = shear.back()->axial_strain - first_strain;
  std::vector<std::size_t> chosen{0, count - 1, peak_index(shear)};
  std::size_t below = 0;  // last row at or below the target; targets only grow
  for (std::size_t k = 1; k + 1 < grid_points; ++k) {
    const double target = first_strain + strain_span * static_cast<double>(k) / static_cast<double>(grid_points - 1);
    while (below + 1 < count && shear[below + 1]->axial_strain <= target) ++below;
    const bool next_is_nearer = below + 1 < count && std::abs(shear[below + 1]->axial_strain - target) <
                                                         std::abs(shear[below]->axial_strain - target);
    chosen.push_back(next_is_nearer ? below + 1 : below);
  }
  std::sort(chosen.begin(), chosen.end());
  chosen.erase(std::unique(chosen.begin(), chosen.end()), chosen.end());
  kept.reserve(chosen.size());
  for (const std::size_t index : chosen) kept.push_back(*shear[index]);
  return kept;
}

}  // namespace triax
