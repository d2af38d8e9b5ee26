#include "orchestrator/study/case_file.h"
#include "orchestrator/study/toml_text.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "engine/contact/jkr_bond.h"
#include "engine/core/content_hash.h"
#include "engine/io/packing_io.h"
#include "engine/protocol/fidelity_presets.h"

namespace triax {
namespace {

using toml_text::closest;
using toml_text::edit_distance;
using toml_text::shown_text;
using toml_text::type_name;

constexpr double kInfinity = std::numeric_limits<double>::infinity();

/// The first kShownErrorLines lines, and how many more there are.
std::string join_lines(const std::vector<std::string>& lines) {
  std::string text;
  for (std::size_t k = 0; k < lines.size() && k < kShownErrorLines; ++k) {
    if (!text.empty()) text += '\n';
    text += lines[k];
  }
  if (lines.size() > kShownErrorLines)
    text += fmt::format("\n… and {} more problems of the same file", lines.size() - kShownErrorLines);
  return text;
}

// ---- how errors name things ---------------------------------------------------------------------

std::string position_text(std::string_view source_name, const toml::source_region& where) {
  if (where.begin.line == 0) return std::string(source_name);
  return fmt::format("{}:{}:{}", source_name, where.begin.line, where.begin.column);
}

// ---- allowed values -----------------------------------------------------------------------------

/// An interval of allowed values and why values outside make no sense.
struct Range {
  double low = -kInfinity;
  double high = kInfinity;
  bool low_open = false;
  bool high_open = false;
  std::string_view reason;

  [[nodiscard]] bool contains(double value) const {
    const bool above = low_open ? value > low : value >= low;
    const bool below = high_open ? value < high : value <= high;
    return above && below;
  }
  [[nodiscard]] std::string text() const {
    std::string bound;
    if (high == kInfinity)
      bound = fmt::format("must be {} {:g}", low_open ? ">" : "≥", low);
    else if (low == -kInfinity)
      bound = fmt::format("must be {} {:g}", high_open ? "<" : "≤", high);
    else
      bound = fmt::format("must be in {}{:g}, {:g}{}", low_open ? '(' : '[', low, high, high_open ? ')' : ']');
    return reason.empty() ? bound : fmt::format("{} ({})", bound, reason);
  }
};

Range positive(std::string_view reason = {}) { return {0.0, kInfinity, true, false, reason}; }
Range non_negative(std::string_view reason = {}) { return {0.0, kInfinity, false, false, reason}; }
Range at_least(double low, std::string_view reason = {}) { return {low, kInfinity, false, false, reason}; }
Range open_closed(double low, double high, std::string_view reason = {}) { return {low, high, true, false, reason}; }
Range open_open(double low, double high, std::string_view reason = {}) { return {low, high, true, true, reason}; }
Range closed(double low, double high, std::string_view reason = {}) { return {low, high, false, false, reason}; }
constexpr double kStepBound = static_cast<double>(kMaximumStageSteps);

// ---- collecting errors --------------------------------------------------------------------------

class Diagnostics {
 public:
  explicit Diagnostics(std::string_view source_name) : source_name_(source_name) {}

  void error(const toml::source_region& where, std::string_view message) {
    errors_.push_back(
        {where.begin.line, where.begin.column, fmt::format("{}: {}", position_text(source_name_, where), message)});
  }
  /// "key = value: message" at the value's position.
  void bad_value(const toml::node& node, std::string_view key, std::string_view message) {
    error(node.source(), fmt::format("{} = {}: {}", key, shown_text(node), message));
  }
  void add_known_key(std::string key) { known_keys_.push_back(std::move(key)); }
  [[nodiscard]] const std::vector<std::string>& known_keys() const { return known_keys_; }
  [[nodiscard]] std::string_view source_name() const { return source_name_; }
  [[nodiscard]] bool empty() const { return errors_.empty(); }
  /// Throws every error collected, in the order of the file.
  [[noreturn]] void raise() {
    std::stable_sort(errors_.begin(), errors_.end(), [](const Located& a, const Located& b) {
      return std::pair(a.line, a.column) < std::pair(b.line, b.column);
    });
    std::vector<std::string> lines;
    for (Located& error : errors_) lines.push_back(std::move(error.text));
    throw CaseFileError(std::move(lines));
  }

 private:
  struct Located {
    toml::source_index line, column;
    std::string text;
  };
  std::string_view source_name_;
  std::vector<Located> errors_;
  std::vector<std::string> known_keys_;  ///< full dotted keys of the layout, for suggestions
};

/// Typed, range-checked access to one table of the layout. Every key asked for is a known key;
/// report_unknown_keys() then names the others.
class TableReader {
 public:
  TableReader(const toml::table* table, std::string path, Diagnostics& diagnostics)
      : table_(table), path_(std::move(path)), diagnostics_(diagnostics) {}

  [[nodiscard]] bool present() const { return table_ != nullptr; }
  [[nodiscard]] const toml::table* table() const { return table_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string key(std::string_view name) const {
    return path_.empty() ? std::string(name) : fmt::format("{}.{}", path_, name);
  }

  /// The node of `name` (nullptr when absent); declares `name` a known key of this table.
  const toml::node* find(std::string_view name) {
    known_.emplace_back(name);
    diagnostics_.add_known_key(key(name));
    return table_ ? table_->get(name) : nullptr;
  }

  std::optional<double> number(std::string_view name, const Range& range) {
    const toml::node* node = find(name);
    if (!node) return std::nullopt;
    return checked_number(*node, key(name), range);
  }

  std::optional<std::int64_t> integer(std::string_view name, const Range& range) {
    const toml::node* node = find(name);
    if (!node) return std::nullopt;
    return checked_integer(*node, key(name), range);
  }

  std::optional<bool> boolean(std::string_view name) {
    const toml::node* node = find(name);
    if (!node) return std::nullopt;
    if (const auto* flag = node->as_boolean()) return flag->get();
    diagnostics_.bad_value(*node, key(name), fmt::format("expected true or false, found {}", type_name(*node)));
    return std::nullopt;
  }

  std::optional<std::string> string(std::string_view name) {
    const toml::node* node = find(name);
    if (!node) return std::nullopt;
    if (const auto* text = node->as_string()) return text->get();
    diagnostics_.bad_value(*node, key(name), fmt::format("expected a string, found {}", type_name(*node)));
    return std::nullopt;
  }

  /// A string that must be one of `allowed`; `reason` (optional) says what the choice is.
  std::optional<std::string> choice(std::string_view name, const std::vector<std::string>& allowed,
                                    std::string_view reason = {}) {
    std::optional<std::string> text = string(name);
    if (!text || std::find(allowed.begin(), allowed.end(), *text) != allowed.end()) return text;
    const std::optional<std::string> suggestion = closest(*text, allowed);
    diagnostics_.bad_value(*table_->get(name), key(name),
                           fmt::format("must be one of \"{}\"{}{}", fmt::join(allowed, "\", \""),
                                       reason.empty() ? "" : fmt::format(" ({})", reason),
                                       suggestion ? fmt::format("; did you mean \"{}\"?", *suggestion) : ""));
    return std::nullopt;
  }

  /// An array whose every element passes `element`; nullopt when absent or any element fails.
  template <class Element, class CheckElement>
  std::optional<std::vector<Element>> array(std::string_view name, CheckElement&& element, bool allow_empty) {
    const toml::node* node = find(name);
    if (!node) return std::nullopt;
    const auto* items = node->as_array();
    if (!items) {
      diagnostics_.bad_value(*node, key(name), fmt::format("expected an array, found {}", type_name(*node)));
      return std::nullopt;
    }
    if (items->empty() && !allow_empty) {
      diagnostics_.bad_value(*node, key(name), "must not be empty");
      return std::nullopt;
    }
    std::vector<Element> values;
    bool all_good = true;
    for (std::size_t k = 0; k < items->size(); ++k) {
      const std::optional<Element> value = element(*items->get(k), fmt::format("{}[{}]", key(name), k));
      all_good = all_good && value.has_value();
      if (value) values.push_back(*value);
    }
    if (!all_good) return std::nullopt;
    return values;
  }

  std::optional<std::vector<double>> numbers(std::string_view name, const Range& range, bool allow_empty) {
    return array<double>(
        name, [&](const toml::node& node, const std::string& key) { return checked_number(node, key, range); },
        allow_empty);
  }
  std::optional<std::vector<std::int64_t>> integers(std::string_view name, const Range& range, bool allow_empty) {
    return array<std::int64_t>(
        name, [&](const toml::node& node, const std::string& key) { return checked_integer(node, key, range); },
        allow_empty);
  }

  /// The sub-table `name`, or an absent reader (also after reporting a non-table value).
  TableReader subtable(std::string_view name) {
    const toml::node* node = find(name);
    const toml::table* sub = node ? node->as_table() : nullptr;
    if (node && !sub)
      diagnostics_.bad_value(*node, key(name),
                             fmt::format("expected a table [{}], found {}", key(name), type_name(*node)));
    return TableReader(sub, key(name), diagnostics_);
  }

  /// Reports every key of the table that was never asked for, with the closest known key.
  void report_unknown_keys() {
    if (!table_) return;
    for (const auto& [name, node] : *table_) {
      if (std::find(known_.begin(), known_.end(), name.str()) != known_.end()) continue;
      const std::string full = key(name.str());
      std::string hint;
      if (const std::optional<std::string> sibling = closest(name.str(), known_)) {
        hint = fmt::format("; did you mean {}?", key(*sibling));
      } else if (const auto elsewhere = known_elsewhere(std::string(name.str()))) {
        hint = fmt::format("; did you mean {}? (it belongs in another table)", *elsewhere);
      } else {
        hint = fmt::format("; the keys here are {}", fmt::join(known_, ", "));
      }
      diagnostics_.error(name.source(), fmt::format("unknown key {} = {}{}", full, shown_text(node), hint));
    }
  }

 private:
  std::optional<double> checked_number(const toml::node& node, const std::string& key, const Range& range) {
    double value = 0.0;
    if (const auto* floating = node.as_floating_point()) {
      value = floating->get();
    } else if (const auto* integral = node.as_integer()) {
      value = static_cast<double>(integral->get());
    } else {
      diagnostics_.bad_value(node, key, fmt::format("expected a number, found {}", type_name(node)));
      return std::nullopt;
    }
    if (!std::isfinite(value)) {
      diagnostics_.bad_value(node, key, fmt::format("must be a finite number; {}", range.text()));
      return std::nullopt;
    }
    if (!range.contains(value)) {
      diagnostics_.bad_value(node, key, range.text());
      return std::nullopt;
    }
    return value;
  }

  std::optional<std::int64_t> checked_integer(const toml::node& node, const std::string& key, const Range& range) {
    const auto* integral = node.as_integer();
    if (!integral) {
      diagnostics_.bad_value(node, key, fmt::format("expected an integer, found {}", type_name(node)));
      return std::nullopt;
    }
    if (!range.contains(static_cast<double>(integral->get()))) {
      diagnostics_.bad_value(node, key, range.text());
      return std::nullopt;
    }
    return integral->get();
  }

  /// A known key of another table whose last part is exactly `name`.
  [[nodiscard]] std::optional<std::string> known_elsewhere(const std::string& name) const {
    for (const std::string& known : diagnostics_.known_keys()) {
      const std::size_t dot = known.rfind('.');
      const std::string_view last =
          dot == std::string::npos ? std::string_view(known) : std::string_view(known).substr(dot + 1);
      if (last == name && known != key(name)) return known;
    }
    return std::nullopt;
  }

  const toml::table* table_;
  std::string path_;
  Diagnostics& diagnostics_;
  std::vector<std::string> known_;
};

// ---- the layout ---------------------------------------------------------------------------------

constexpr double kMetrePerMillimetre = 1e-3;

/// `value` × 10^`exponent` as the nearest double to the decimal the user wrote: 0.15 mm becomes
/// exactly the double of 0.15e-3 m, so that a file listing the reference PSD hashes as the
/// reference itself (a product 0.15 × 1e-3 may differ in the last bit).
double shift_decimal(double value, int exponent) {
  const std::string decimal = fmt::format("{}e{}", value, exponent);
  double shifted = value;
  std::from_chars(decimal.data(), decimal.data() + decimal.size(), shifted);
  return shifted;
}
double pascals_from_kilopascals(double kilopascals) { return shift_decimal(kilopascals, 3); }
double metres_from_millimetres(double millimetres) { return shift_decimal(millimetres, -3); }

std::optional<DensityClass> density_from(const std::optional<std::string>& text) {
  if (!text) return std::nullopt;
  return *text == "loose" ? DensityClass::loose : DensityClass::medium_dense;
}

/// Smallest particle count of `description`'s PSD that keeps the cell thick enough.
std::int64_t smallest_viable_particle_count(CaseDescription description) {
  const auto viable = [&](std::int64_t count) {
    description.fidelity.particle_count = count;
    const double smallest = smallest_cell_edge(description);
    return smallest >= minimum_cell_edge(description) && smallest >= minimum_cell_height(description);
  };
  std::int64_t high = std::max<std::int64_t>(kMinimumParticleCount, 1);
  while (!viable(high)) {
    if (high > (std::int64_t{1} << 40)) return high;
    high *= 2;
  }
  std::int64_t low = high / 2;  // not viable, or below the minimum
  while (high - low > 1) {
    const std::int64_t middle = low + (high - low) / 2;
    (viable(middle) ? high : low) = middle;
  }
  return std::max(high, kMinimumParticleCount);
}

/// Where to point at for a check on a value the table may not set: the first of `candidates`
/// present, else the table itself.
const toml::source_region& where_of(std::initializer_list<const toml::node*> candidates, const toml::table& table) {
  for (const toml::node* node : candidates)
    if (node) return node->source();
  return table.source();
}

/// The cell must stay at least twice the interaction range thick for the whole test (a sphere
/// must never meet two images of another): checked on the densest cube, shortened by the shear.
void validate_cell_thickness(const CaseDescription& description, Diagnostics& diagnostics, const std::string& key,
                             const std::string& final_strain_key, const toml::node* count_node,
                             const toml::source_region& where) {
  const std::int64_t count = description.fidelity.particle_count;
  const double minimum_edge = minimum_cell_edge(description);
  const double reach = 0.5 * minimum_edge - description.psd.max_diameter() - description.neighbour_skin();
  const std::string range_text = fmt::format(
      "2 × (largest diameter {:.4g} mm + neighbour skin {:.3g} mm{}) = {:.4g} mm",
      description.psd.max_diameter() / kMetrePerMillimetre, description.neighbour_skin() / kMetrePerMillimetre,
      reach > 1e-3 * minimum_edge ? fmt::format(" + bond reach {:.3g} mm", reach / kMetrePerMillimetre) : "",
      minimum_edge / kMetrePerMillimetre);
  const double compressed_edge = smallest_cell_edge(description) * std::exp(description.fidelity.final_axial_strain);
  const std::string value = count_node ? shown_text(*count_node) : fmt::format("{}", count);
  const std::string origin = count_node ? "" : fmt::format(" (from preset \"{}\")", description.fidelity.preset);
  if (count < kMinimumParticleCount) {
    diagnostics.error(
        where,
        fmt::format(
            "{} = {}{}: must be ≥ {}: the periodic cell must be at least twice the interaction range on every edge; "
            "{} spheres of this PSD compressed to solid fraction {:g} make a cubic cell of {:.4g} mm, against {}",
            key, value, origin, kMinimumParticleCount, count, kDensestSolidFraction,
            compressed_edge / kMetrePerMillimetre, range_text));
    return;
  }
  const double smallest_edge = smallest_cell_edge(description);
  if (smallest_edge >= minimum_edge) {
    const double minimum_height = minimum_cell_height(description);
    if (smallest_edge >= minimum_height) return;
    const double longest = std::log(compressed_edge / minimum_height);
    diagnostics.error(
        where, fmt::format(
                   "{} = {}{}: too few spheres for this shear: compressed to solid fraction {:g} they make a cubic "
                   "cell of {:.4g} mm, and the shear to final_axial_strain {:g} shortens it to {:.4g} mm = {:.2f} "
                   "largest diameters ({:.4g} mm), below {:g}: a column of spheres locks across the cell and q "
                   "spikes (docs/case-file.md); use particle_count ≥ {}{}",
                   key, value, origin, kDensestSolidFraction, compressed_edge / kMetrePerMillimetre,
                   description.fidelity.final_axial_strain, smallest_edge / kMetrePerMillimetre,
                   smallest_edge / description.psd.max_diameter(), description.psd.max_diameter() / kMetrePerMillimetre,
                   kLockedColumnHeight, smallest_viable_particle_count(description),
                   longest > 0.0 ? fmt::format(", or {} ≤ {:.3f}", final_strain_key, longest) : std::string()));
    return;
  }
  const double longest_shear = std::log(compressed_edge / minimum_edge);
  const std::string shorter_shear =
      longest_shear > 0.0 ? fmt::format(", or {} ≤ {:.3f}", final_strain_key, longest_shear) : "";
  diagnostics.error(
      where,
      fmt::format(
          "{} = {}{}: too few spheres for this case: compressed to solid fraction {:g} they make a cubic cell of "
          "{:.4g} mm, and the shear to final_axial_strain {:g} shortens it to {:.4g} mm, below twice the "
          "interaction range, {}; use particle_count ≥ {}{}",
          key, value, origin, kDensestSolidFraction, compressed_edge / kMetrePerMillimetre,
          description.fidelity.final_axial_strain, smallest_edge / kMetrePerMillimetre, range_text,
          smallest_viable_particle_count(description), shorter_shear));
}

/// The spheres must fit the machine's memory (kBytesPerSphere each): refused at once rather than
/// failing after gigabytes. Returns whether they do.
bool validate_memory(const CaseDescription& description, Diagnostics& diagnostics, const std::string& key,
                     const toml::node* count_node, const toml::source_region& where) {
  const double memory = machine_memory_bytes();
  const double needed = static_cast<double>(description.fidelity.particle_count) * kBytesPerSphere;
  if (memory <= 0.0 || needed <= memory) return true;
  diagnostics.error(
      where,
      fmt::format("{} = {}{}: {} spheres need about {:.3g} GB of memory ({:g} bytes each), more than this "
                  "machine's {:.3g} GB; use particle_count ≤ {}",
                  key, count_node ? shown_text(*count_node) : fmt::format("{}", description.fidelity.particle_count),
                  count_node ? "" : fmt::format(" (from preset \"{}\")", description.fidelity.preset),
                  description.fidelity.particle_count, needed / 1e9, kBytesPerSphere, memory / 1e9,
                  static_cast<std::int64_t>(memory / kBytesPerSphere)));
  return false;
}

/// The shear's steps, final_axial_strain / (shear_strain_rate Δt), must stay within kMaximumStageSteps.
void validate_shear_steps(const CaseDescription& description, Diagnostics& diagnostics, const std::string& rate_key,
                          const std::string& strain_key, const toml::source_region& where) {
  if (description.psd.classes.empty() || description.fidelity.shear_strain_rate <= 0.0) return;
  const double time_step = description.shear_time_step();
  const double steps = description.fidelity.final_axial_strain / (description.fidelity.shear_strain_rate * time_step);
  if (!(time_step > 0.0) || steps <= kStepBound) return;
  diagnostics.error(where, fmt::format("{} = {:g} with {} = {:g} makes a shear of {:.3g} time steps (Δt = {:.3g} s), "
                                       "more than {:g}; use {} ≥ {:.3g} 1/s",
                                       rate_key, description.fidelity.shear_strain_rate, strain_key,
                                       description.fidelity.final_axial_strain, steps, time_step, kStepBound, rate_key,
                                       description.fidelity.final_axial_strain / (kStepBound * time_step)));
}

void apply_material(TableReader& table, Material& material) {
  if (auto v = table.number("young_modulus", positive("Young's modulus E, Pa"))) material.young_modulus = *v;
  if (auto v = table.number("poisson_ratio", open_open(-1.0, 0.5, "Poisson's ratio ν of an isotropic elastic solid")))
    material.poisson_ratio = *v;
  if (auto v = table.number("density", positive("kg/m³"))) material.density = *v;
}

std::string entries(std::size_t count) { return fmt::format("{} {}", count, count == 1 ? "entry" : "entries"); }

void apply_psd(TableReader& table, ParticleSizeDistribution& psd, Diagnostics& diagnostics) {
  const auto diameters = table.numbers("diameters_mm", positive("diameters, mm"), false);
  const auto counts = table.integers("counts", at_least(1, "spheres per diameter"), false);
  const toml::node* diameters_node = table.present() ? table.table()->get("diameters_mm") : nullptr;
  const toml::node* counts_node = table.present() ? table.table()->get("counts") : nullptr;
  if (table.present() && (!diameters_node || !counts_node)) {
    diagnostics.error(
        table.table()->source(),
        fmt::format("[{}] needs both diameters_mm and counts (omit the table for the reference PSD)", table.path()));
    return;
  }
  if (!diameters || !counts) return;
  if (diameters->size() != counts->size()) {
    diagnostics.bad_value(*counts_node, table.key("counts"),
                          fmt::format("has {} but {} has {}; give one count per diameter", entries(counts->size()),
                                      table.key("diameters_mm"), entries(diameters->size())));
    return;
  }
  psd.classes.clear();
  for (std::size_t k = 0; k < diameters->size(); ++k)
    psd.classes.push_back({metres_from_millimetres((*diameters)[k]), (*counts)[k]});
}

struct ProtocolNodes {
  const toml::node* snapshot_strains = nullptr;
  const toml::node* shear_record_strain = nullptr;
  bool sets_generation_friction = false;
  bool sets_gas_velocity = false;
  bool sets_target_void_ratio = false;
  bool sets_target_bonds = false;
  bool sets_target_void_ratio_offset = false;
  bool paper_targets = false;  ///< targets = "paper"
};

bool sets(const TableReader& table, std::string_view key) { return table.present() && table.table()->contains(key); }

ProtocolNodes apply_protocol(TableReader& table, CaseDescription& description) {
  ProtocolNodes nodes;
  const Range friction = non_negative("Coulomb friction coefficient μ, dimensionless");
  if (auto v = table.number("generation_friction", friction)) description.generation_friction = *v;
  nodes.sets_generation_friction = table.present() && table.table()->contains("generation_friction");
  if (auto v = table.number("shear_friction", friction)) description.shear_friction = *v;
  if (auto v = table.number("initial_solid_fraction",
                            open_closed(0.0, 0.6,
                                        "of the generated gas: a random gas of spheres cannot be placed "
                                        "without overlaps much above 0.6")))
    description.initial_solid_fraction = *v;
  if (auto v = table.number("first_pressure_kpa", positive("stage 2 target mean stress, kPa")))
    description.first_pressure = pascals_from_kilopascals(*v);
  if (auto v = table.number("bonding_pressure_kpa", positive("mean stress where bonds form, kPa")))
    description.bonding_pressure = pascals_from_kilopascals(*v);
  if (auto v = table.number("damping_fraction", non_negative("docs/model.md#damping, dimensionless")))
    description.damping_fraction = *v;
  if (auto v = table.number("damping_frequency", positive("docs/model.md#damping, 1/s")))
    description.damping_frequency = *v;
  if (auto v = table.boolean("preparation_rotation")) description.preparation_rotation = *v;
  if (auto v = table.numbers("snapshot_strains", non_negative("axial true strains of the shear"), true))
    description.snapshot_strains = *v;
  nodes.snapshot_strains = table.present() ? table.table()->get("snapshot_strains") : nullptr;
  if (auto v = table.integer(
          "record_interval",
          closed(0, kStepBound, "steps between rows of the isotropic stages; 0 = one row every 1000 steps")))
    description.record_interval = *v;
  if (auto v =
          table.number("shear_record_strain", open_closed(0.0, 0.01, "axial true strain between rows of the shear")))
    description.shear_record_strain = *v;
  nodes.shear_record_strain = table.present() ? table.table()->get("shear_record_strain") : nullptr;
  // docs/preparation.md
  if (auto v =
          table.number("gas_velocity", non_negative("standard deviation of each velocity component of the gas, m/s")))
    description.gas_velocity = *v;
  if (auto v = table.number("target_void_ratio",
                            closed(0.0, 3.0, "void ratio at the start of shear the preparation aims at; 0 = none")))
    description.target_void_ratio = *v;
  if (auto v =
          table.integer("target_bonds", non_negative("bonds the bonding event creates (touching pairs of the prepared "
                                                     "sample); 0 = none")))
    description.target_bonds = *v;
  if (auto v = table.number("target_void_ratio_offset",
                            closed(-0.1, 0.1, "fall of e from the prepared sample to the start of shear")))
    description.target_void_ratio_offset = *v;
  if (auto v = table.choice("targets", {"none", "paper"},
                            "\"paper\": the reference paper's void ratio and bond count of the density"))
    nodes.paper_targets = *v == "paper";
  if (auto v = table.choice("bonded_sliding_limit",
                            {to_string(BondedSlidingLimit::paper), to_string(BondedSlidingLimit::adhesive)},
                            "the cap of a bonded pair's tangential force: μ max(Fn, 0) (paper) or μ (Fn + 2 Fnc) "
                            "(adhesive), docs/model.md#tangential-force"))
    description.bonded_sliding_limit = *v == "paper" ? BondedSlidingLimit::paper : BondedSlidingLimit::adhesive;
  nodes.sets_gas_velocity = sets(table, "gas_velocity");
  nodes.sets_target_void_ratio = sets(table, "target_void_ratio");
  nodes.sets_target_bonds = sets(table, "target_bonds");
  nodes.sets_target_void_ratio_offset = sets(table, "target_void_ratio_offset");
  return nodes;
}

struct FidelityNodes {
  const toml::node* preset = nullptr;
  const toml::node* particle_count = nullptr;
  const toml::node* final_axial_strain = nullptr;
  const toml::node* min_steps = nullptr;
  const toml::node* max_steps = nullptr;
  const toml::node* shear_strain_rate = nullptr;
};

FidelityNodes apply_fidelity(TableReader& table, Fidelity& fidelity) {
  FidelityNodes nodes;
  const std::vector<std::string> presets(kFidelityPresetNames.begin(), kFidelityPresetNames.end());
  if (auto name = table.choice("preset", presets)) fidelity = fidelity_preset(*name);
  if (auto v = table.integer("particle_count", closed(1, 1e9, "spheres in the cell"))) fidelity.particle_count = *v;
  if (auto v = table.number("time_step_factor",
                            open_closed(0.0, 0.5,
                                        "c in Δt = c·Δt_R; the stiffest scene of the model's range (σc = 10 MPa, "
                                        "Γ = 100 J/m², sheared) is stable to c = 0.8 and unstable from 0.85–0.9; "
                                        "0.5 keeps a margin of 1.7 (docs/stability.md)")))
    fidelity.time_step_factor = *v;
  if (auto v = table.number("shear_time_step_factor",
                            open_closed(0.0, 0.5,
                                        "c of the shear alone, Δt = c·Δt_R from the start of shear; the bound is "
                                        "time_step_factor's (docs/stability.md)")))
    fidelity.shear_time_step_factor = *v;
  if (auto v = table.number("shear_strain_rate",
                            open_closed(0.0, 0.1, "axial true strain rate, 1/s; faster is far from quasi-static")))
    fidelity.shear_strain_rate = *v;
  if (auto v = table.number("final_axial_strain",
                            open_closed(0.0, 0.7,
                                        "true axial strain where the shear stops; beyond 0.7 the cell is "
                                        "flattened to half its height")))
    fidelity.final_axial_strain = *v;
  if (auto v = table.number("preparation_inertial_number",
                            open_closed(0.0, 1.0, "dimensionless; quasi-static needs ≲ 1e-3")))
    fidelity.preparation_inertial_number = *v;
  if (auto v = table.integer("first_compression_min_steps", closed(0, kStepBound, "time steps")))
    fidelity.first_compression_min_steps = *v;
  if (auto v = table.integer("first_compression_max_steps", closed(1, kStepBound, "time steps")))
    fidelity.first_compression_max_steps = *v;
  if (auto v = table.integer("equilibration_steps", closed(1, kStepBound, "time steps")))
    fidelity.equilibration_steps = *v;
  if (auto stop = table.choice("shear_stop", {to_string(ShearStop::final_strain), to_string(ShearStop::after_peak)},
                               "where the shear ends: at final_axial_strain, or once the peak of q is passed and "
                               "confirmed, docs/early-stop.md"))
    fidelity.shear_stop = *stop == to_string(ShearStop::after_peak) ? ShearStop::after_peak : ShearStop::final_strain;
  if (const toml::table* t = table.table()) {
    nodes.preset = t->get("preset");
    nodes.particle_count = t->get("particle_count");
    nodes.final_axial_strain = t->get("final_axial_strain");
    nodes.min_steps = t->get("first_compression_min_steps");
    nodes.max_steps = t->get("first_compression_max_steps");
    nodes.shear_strain_rate = t->get("shear_strain_rate");
  }
  return nodes;
}

/// The targets of `targets = "paper"` (scaled to the case's sphere count), and the knobs a
/// targeted preparation starts from unless the table sets them (docs/preparation.md).
void apply_preparation_targets(const ProtocolNodes& nodes, CaseDescription& d) {
  const PreparationDefaults defaults = preparation_defaults(d.density);
  if (nodes.paper_targets) {
    const PaperTargets paper = paper_targets(d.density);
    if (!nodes.sets_target_void_ratio) d.target_void_ratio = paper.void_ratio;
    if (!nodes.sets_target_bonds)
      d.target_bonds = std::max<std::int64_t>(
          1, std::llround(static_cast<double>(paper.bonds) * static_cast<double>(d.fidelity.particle_count) /
                          static_cast<double>(kPaperParticleCount)));
  }
  if (!nodes.sets_target_void_ratio_offset) d.target_void_ratio_offset = defaults.target_void_ratio_offset;
  if (!d.has_void_ratio_target() && d.target_bonds == 0) return;
  if (!nodes.sets_generation_friction) d.generation_friction = defaults.generation_friction;
  if (!nodes.sets_gas_velocity) d.gas_velocity = defaults.gas_velocity;
}

/// packing_file (docs/case-file.md): the file, relative to the case (or study) file's folder, read
/// by the packing reader; its spheres within the PSD's sizes; no preparation targets; its sphere
/// count is the case's particle count.
void apply_packing_file(const toml::node& node, const std::string& key, const std::string& given,
                        const FidelityNodes& fidelity_nodes, const std::string& particle_count_key,
                        CaseDescription& description, Diagnostics& diagnostics) {
  std::filesystem::path path(given);
  if (path.is_relative()) path = std::filesystem::path(diagnostics.source_name()).parent_path() / path;
  std::error_code error;
  if (given.empty() || !std::filesystem::is_regular_file(path, error)) {
    diagnostics.bad_value(node, key,
                          fmt::format("no such file {} (a CSV or LAMMPS data file as `triax export` writes; a relative "
                                      "path is relative to the folder of this file)",
                                      path.string()));
    return;
  }
  Packing packing;
  try {
    packing = read_packing(path);
  } catch (const std::exception& e) {
    diagnostics.bad_value(node, key, fmt::format("cannot be read as a packing: {}", e.what()));
    return;
  }
  const double smallest = description.psd.min_diameter(), largest = description.psd.max_diameter();
  const double slack = 1e-9 * largest;  // the file's decimal digits
  for (std::size_t i = 0; i < packing.size(); ++i) {
    const double diameter = 2.0 * packing.radii[i];
    if (diameter < smallest - slack || diameter > largest + slack) {
      diagnostics.bad_value(
          node, key,
          fmt::format("sphere {} has diameter {:.6g} m, outside the PSD's [{:.6g}, {:.6g}] m: the time step and the "
                      "neighbour skin come from the PSD's smallest sphere and the cell rules from its largest; set "
                      "[psd] to the packing's sizes",
                      i, diameter, smallest, largest));
      return;
    }
  }
  if (description.has_void_ratio_target() || description.target_bonds > 0) {
    diagnostics.bad_value(node, key,
                          "a given packing is not prepared to a target: remove protocol.targets, target_void_ratio "
                          "and target_bonds");
    return;
  }
  const auto count = static_cast<std::int64_t>(packing.size());
  if (fidelity_nodes.particle_count && fidelity_nodes.particle_count->value<std::int64_t>() != count) {
    diagnostics.bad_value(
        *fidelity_nodes.particle_count, particle_count_key,
        fmt::format("is {} but packing_file {} holds {} spheres: omit it or set it to {}",
                    *fidelity_nodes.particle_count->value<std::int64_t>(), path.string(), count, count));
    return;
  }
  std::ifstream in(path, std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  description.packing_file = std::filesystem::absolute(path).lexically_normal().string();
  description.packing_sha256 = sha256_hex(bytes);
  description.fidelity.particle_count = count;
}

std::string normalised_prefix(std::string_view key_prefix) {
  while (!key_prefix.empty() && key_prefix.back() == '.') key_prefix.remove_suffix(1);
  return std::string(key_prefix);
}

void apply_case_table(const toml::table& table, CaseDescription& description, Diagnostics& diagnostics,
                      std::string_view key_prefix) {
  TableReader root(&table, normalised_prefix(key_prefix), diagnostics);
  if (auto v = root.string("name")) {
    if (const std::string problem = case_name_problem(*v); problem.empty())
      description.name = *v;
    else
      diagnostics.bad_value(*table.get("name"), root.key("name"), problem);
  }
  const auto density = density_from(root.choice("density", {"loose", "medium_dense"}));
  if (density) description.density = *density;
  if (auto v = root.number("bond_strength", non_negative("work of adhesion Γ, J/m²; 0 = uncemented")))
    description.bond_strength = *v;
  const Range confining = positive("confining pressure σc; it may be below the bonding pressure (the servo unloads)");
  const auto pascals = root.number("confining_pressure", confining);
  const auto kilopascals = root.number("confining_pressure_kpa", confining);
  const toml::node* pascals_node = table.get("confining_pressure");
  const toml::node* kilopascals_node = table.get("confining_pressure_kpa");
  if (pascals_node && kilopascals_node) {
    diagnostics.bad_value(*kilopascals_node, root.key("confining_pressure_kpa"),
                          fmt::format("give the confining pressure once: {} = {} is set too (at {}); keep one of them",
                                      root.key("confining_pressure"), shown_text(*pascals_node),
                                      position_text(diagnostics.source_name(), pascals_node->source())));
  } else if (pascals) {
    description.confining_pressure = *pascals;
  } else if (kilopascals) {
    description.confining_pressure = pascals_from_kilopascals(*kilopascals);
  }
  if (auto v = root.integer("seed", non_negative("generation RNG seed")))
    description.seed = static_cast<std::uint64_t>(*v);

  TableReader material = root.subtable("material");
  apply_material(material, description.material);
  TableReader psd = root.subtable("psd");
  apply_psd(psd, description.psd, diagnostics);
  TableReader protocol = root.subtable("protocol");
  const ProtocolNodes protocol_nodes = apply_protocol(protocol, description);
  if (density && !protocol_nodes.sets_generation_friction)
    description.generation_friction = default_generation_friction(*density);
  TableReader fidelity = root.subtable("fidelity");
  const FidelityNodes fidelity_nodes = apply_fidelity(fidelity, description.fidelity);

  apply_preparation_targets(protocol_nodes, description);
  if (const auto packing_file = root.string("packing_file"))
    apply_packing_file(*table.get("packing_file"), root.key("packing_file"), *packing_file, fidelity_nodes,
                       fidelity.key("particle_count"), description, diagnostics);

  for (TableReader* reader : {&root, &material, &psd, &protocol, &fidelity}) reader->report_unknown_keys();

  // Checks across keys, on the resulting description.
  const Fidelity& knobs = description.fidelity;
  if (knobs.first_compression_max_steps < knobs.first_compression_min_steps) {
    const toml::source_region& where = where_of({fidelity_nodes.max_steps, fidelity_nodes.min_steps}, table);
    diagnostics.error(where,
                      fmt::format("{} = {} is below {} = {}: the stage would have to stop before it may",
                                  fidelity.key("first_compression_max_steps"), knobs.first_compression_max_steps,
                                  fidelity.key("first_compression_min_steps"), knobs.first_compression_min_steps));
  }
  if (const auto* strains = protocol_nodes.snapshot_strains ? protocol_nodes.snapshot_strains->as_array() : nullptr) {
    for (std::size_t k = 0; k < strains->size(); ++k) {
      const toml::node& node = *strains->get(k);
      const std::optional<double> strain = node.value<double>();
      if (strain && *strain > knobs.final_axial_strain)
        diagnostics.bad_value(node, fmt::format("{}[{}]", protocol.key("snapshot_strains"), k),
                              fmt::format("must be in [0, {:g}], the shear ends at final_axial_strain = {:g}",
                                          knobs.final_axial_strain, knobs.final_axial_strain));
    }
  }
  if (knobs.final_axial_strain / description.shear_record_strain < kMinimumShearRows) {
    const toml::source_region& where =
        where_of({protocol_nodes.shear_record_strain, fidelity_nodes.final_axial_strain, fidelity_nodes.preset}, table);
    diagnostics.error(where, fmt::format("{} = {:g} gives {:.0f} rows over the shear to {} = {:g}; a curve needs at "
                                         "least {:g} rows to locate its peak: set it to at most {:g}",
                                         protocol.key("shear_record_strain"), description.shear_record_strain,
                                         knobs.final_axial_strain / description.shear_record_strain,
                                         fidelity.key("final_axial_strain"), knobs.final_axial_strain,
                                         kMinimumShearRows, knobs.final_axial_strain / kMinimumShearRows));
  }
  const toml::node* particle_count_node = fidelity_nodes.particle_count;
  const bool particle_count_accepted =
      !particle_count_node ||
      (particle_count_node->is_integer() && particle_count_node->value<std::int64_t>() == knobs.particle_count);
  const bool fits_memory =
      !particle_count_accepted ||
      validate_memory(description, diagnostics, fidelity.key("particle_count"), particle_count_node,
                      where_of({particle_count_node, fidelity_nodes.preset}, table));
  validate_shear_steps(
      description, diagnostics, fidelity.key("shear_strain_rate"), fidelity.key("final_axial_strain"),
      where_of({fidelity_nodes.shear_strain_rate, fidelity_nodes.final_axial_strain, fidelity_nodes.preset}, table));
  if (!description.psd.classes.empty() && particle_count_accepted && fits_memory) {
    const toml::node* psd_node = table.get("psd");
    validate_cell_thickness(
        description, diagnostics, fidelity.key("particle_count"), fidelity.key("final_axial_strain"),
        particle_count_node,
        where_of({particle_count_node, fidelity_nodes.preset, fidelity_nodes.final_axial_strain, psd_node}, table));
  }
}

}  // namespace

CaseFileError::CaseFileError(std::vector<std::string> errors)
    : std::runtime_error(join_lines(errors)), errors_(std::move(errors)) {}

std::string case_name_problem(std::string_view name) {
  if (name.empty()) return "must not be empty (it names the case's files)";
  if (name == "." || name == "..") return "must be a plain file name, not \".\" or \"..\" (it names the case's files)";
  if (name.find('/') != std::string_view::npos || name.find('\\') != std::string_view::npos)
    return "must be a plain file name without '/' or '\\' (it names the case's files, which stay in the results "
           "folder)";
  if (std::any_of(name.begin(), name.end(), [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; }))
    return "must not contain control characters (it names the case's files)";
  if (name.size() > kMaximumCaseNameBytes)
    return fmt::format("is {} bytes long; at most {} (it names the case's files)", name.size(), kMaximumCaseNameBytes);
  return {};
}

double machine_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page_size = ::sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page_size > 0 ? static_cast<double>(pages) * static_cast<double>(page_size) : 0.0;
}

double default_generation_friction(DensityClass density) { return density == DensityClass::loose ? 0.3 : 0.1; }

PaperTargets paper_targets(DensityClass density) {
  return density == DensityClass::loose ? PaperTargets{0.698, 7526} : PaperTargets{0.617, 12225};
}

PreparationDefaults preparation_defaults(DensityClass density) {
  // Measured at 5206 spheres (docs/preparation.md#measurements).
  return density == DensityClass::loose ? PreparationDefaults{0.22, 1e-6, 0.004} : PreparationDefaults{0.1, 0.0, 0.003};
}

double minimum_cell_edge(const CaseDescription& description) {
  const double largest_diameter = description.psd.max_diameter();
  double bond_reach = 0.0;  // m; the largest pair has the largest |α_break| (it grows as R*^(1/3))
  if (description.bond_strength > 0.0 && largest_diameter > 0.0) {
    const JkrBond bond(description.material.effective_modulus(), 0.25 * largest_diameter, description.bond_strength);
    bond_reach = -bond.break_overlap();
  }
  return 2.0 * (largest_diameter + bond_reach + description.neighbour_skin());
}

double minimum_cell_height(const CaseDescription& description) {
  return kLockedColumnHeight * description.psd.max_diameter();
}

double smallest_cell_edge(const CaseDescription& description) {
  const double densest_edge =
      description.generation_cell_edge() * std::cbrt(description.initial_solid_fraction / kDensestSolidFraction);
  return densest_edge * std::exp(-description.fidelity.final_axial_strain);
}

void apply_case_table(const toml::table& table, CaseDescription& description, std::string_view source_name,
                      std::string_view key_prefix) {
  Diagnostics diagnostics(source_name);
  apply_case_table(table, description, diagnostics, key_prefix);
  if (!diagnostics.empty()) diagnostics.raise();
}

CaseDescription parse_case_toml(std::string_view text, std::string_view source_name) {
  toml::table table;
  try {
    table = toml::parse(text, source_name);
  } catch (const toml::parse_error& error) {
    throw CaseFileError(
        {fmt::format("{}: TOML syntax error: {}", position_text(source_name, error.source()), error.description())});
  }
  Diagnostics diagnostics(source_name);
  CaseDescription description;
  description.name = std::filesystem::path(source_name).stem().string();
  apply_case_table(table, description, diagnostics, {});
  const toml::source_region start{{1, 1}, {1, 1}, nullptr};
  for (const std::string_view required : {"density", "bond_strength"})
    if (!table.contains(required))
      diagnostics.error(start, fmt::format("missing key {}: a case file must set it", required));
  if (!table.contains("confining_pressure") && !table.contains("confining_pressure_kpa"))
    diagnostics.error(start,
                      "missing key confining_pressure (Pa) or confining_pressure_kpa (kPa): a case file "
                      "must set exactly one of them");
  if (!diagnostics.empty()) diagnostics.raise();
  return description;
}

CaseDescription read_case_file(const std::filesystem::path& path) {
  std::error_code ignored;
  if (std::filesystem::is_directory(path, ignored))
    throw CaseFileError({fmt::format("{}: is a folder, not a case file", path.string())});
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CaseFileError({fmt::format("{}: cannot open the case file: {}", path.string(), std::strerror(errno))});
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw CaseFileError({fmt::format("{}: cannot read the case file", path.string())});
  return parse_case_toml(text.str(), path.string());
}

}  // namespace triax
