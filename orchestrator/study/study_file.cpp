#include "orchestrator/study/study_file.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <utility>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include "engine/core/content_hash.h"
#include "orchestrator/study/case_file.h"
#include "orchestrator/study/toml_text.h"

namespace triax {
namespace {

using toml_text::closest;
using toml_text::edit_distance;
using toml_text::shown_text;
using toml_text::type_name;
using toml_text::value_text;

// ---- how errors name things (as case_file.cpp does) ---------------------------------------------

struct Position {
  toml::source_index line = 0, column = 0;  ///< 1-based; line 0: no position

  friend bool operator<(const Position& a, const Position& b) {
    return std::pair(a.line, a.column) < std::pair(b.line, b.column);
  }
  friend bool operator<=(const Position& a, const Position& b) { return !(b < a); }
};

Position position_of(const toml::source_region& where) { return {where.begin.line, where.begin.column}; }

std::string position_text(std::string_view source_name, Position where) {
  if (where.line == 0) return std::string(source_name);
  return fmt::format("{}:{}:{}", source_name, where.line, where.column);
}

std::string did_you_mean(std::string_view word, const std::vector<std::string>& candidates) {
  const std::optional<std::string> suggestion = closest(word, candidates);
  return suggestion ? fmt::format("; did you mean {}?", *suggestion) : "";
}

// ---- collecting errors --------------------------------------------------------------------------

/// Errors of the whole study, deduplicated (the same base value is checked in every case) and
/// raised at once in file order.
class StudyErrors {
 public:
  explicit StudyErrors(std::string_view source_name) : source_name_(source_name) {}

  void error(Position where, std::string_view message) {
    add(where, fmt::format("{}: {}", position_text(source_name_, where), message));
  }
  void error(const toml::source_region& where, std::string_view message) { error(position_of(where), message); }
  /// "key = value: message" at the value's position.
  void bad_value(const toml::node& node, std::string_view key, std::string_view message) {
    error(node.source(), fmt::format("{} = {}: {}", key, shown_text(node), message));
  }

  /// One already formatted line ("file:line:column: ..."), found while validating `case_name`.
  void add_case_error(Position where, std::string text, const std::string& case_name, bool names_its_case) {
    const std::size_t index = add(where, std::move(text));
    Located& located = errors_[index];
    if (!names_its_case) located.names_its_case = false;
    if (located.case_count++ == 0) located.first_case = case_name;
  }

  [[nodiscard]] bool empty() const { return errors_.empty() && unlocated_cases_ == 0; }

  /// Whether one more failing case may be parsed again for the positions of its errors (a parse
  /// each: a few of them keep a refusal linear in the file's size).
  bool locate_another_case() { return located_cases_++ < kLocatedCases; }
  /// A failing case beyond those: counted, and named in the last line.
  void count_unlocated_case(const std::string& case_name) {
    if (unlocated_cases_++ == 0) first_unlocated_case_ = case_name;
  }

  /// Throws every error collected, in the order of the file. An error found in some of the
  /// `case_count` cases only (a check across keys) names the cases it was found in.
  [[noreturn]] void raise(std::size_t case_count) {
    std::stable_sort(errors_.begin(), errors_.end(),
                     [](const Located& a, const Located& b) { return a.where < b.where; });
    std::vector<std::string> lines;
    for (Located& error : errors_) {
      std::string line = std::move(error.text);
      if (!error.names_its_case && error.case_count > 0 && error.case_count < case_count)
        line += error.case_count == 1
                    ? fmt::format(" (in case {})", error.first_case)
                    : fmt::format(" (in {} of the {} cases, e.g. {})", error.case_count, case_count, error.first_case);
      lines.push_back(std::move(line));
    }
    if (unlocated_cases_ > 0)
      lines.push_back(fmt::format("{}: {} more cases have problems (the first: {}); correct the ones above first",
                                  source_name_, unlocated_cases_, first_unlocated_case_));
    throw CaseFileError(std::move(lines));
  }

 private:
  struct Located {
    Position where;
    std::string text;
    std::size_t case_count = 0;  ///< cases it was found in (0: not a per-case error)
    std::string first_case;
    bool names_its_case = true;  ///< the position alone tells which cases (an axis value)
  };

  std::size_t add(Position where, std::string text) {
    const auto [found, inserted] = index_of_text_.emplace(text, errors_.size());
    if (inserted) errors_.push_back(Located{where, std::move(text), 0, {}, true});
    return found->second;
  }

  static constexpr std::size_t kLocatedCases = 20;
  std::string_view source_name_;
  std::vector<Located> errors_;
  std::map<std::string, std::size_t> index_of_text_;
  std::size_t located_cases_ = 0, unlocated_cases_ = 0;
  std::string first_unlocated_case_;
};

/// The position at the start of a line of CaseFileError ("file:line:column: ..."); line 0 when the
/// line has none.
Position position_in_error(std::string_view line, std::string_view source_name) {
  if (!line.starts_with(source_name) || line.substr(source_name.size()).size() < 2 || line[source_name.size()] != ':')
    return {};
  std::string_view rest = line.substr(source_name.size() + 1);
  Position where;
  const auto [after_line, line_status] = std::from_chars(rest.data(), rest.data() + rest.size(), where.line);
  if (line_status != std::errc() || after_line == rest.data() + rest.size() || *after_line != ':') return {};
  const char* column_start = after_line + 1;
  const auto [after_column, column_status] = std::from_chars(column_start, rest.data() + rest.size(), where.column);
  if (column_status != std::errc() || after_column == column_start) return {};
  return where;
}

// ---- the layout ---------------------------------------------------------------------------------

const std::vector<std::string> kTopLevelKeys{"name", "description", "base", "matrix", "analysis"};
const std::vector<std::string> kAnalysisKeys{"outputs", "lab_peaks"};
const std::vector<std::string> kAnalysisOutputNames{"peak", "critical_state"};

/// One axis of [matrix] as the file writes it.
struct AxisEntry {
  std::string path;                    ///< dotted case key
  std::string spelled;                 ///< as written under [matrix]: `"fidelity.seed"` or fidelity.seed
  std::vector<std::string> toml_keys;  ///< the keys from [matrix] down to the axis
  Position key_position;
  const toml::node* node = nullptr;  ///< the axis' value in the first parse (an array when valid)
  std::vector<toml::source_region> value_regions;
  std::vector<std::string> value_texts;
  bool valid = false;
};

/// The leaves of [matrix], nested tables (dotted keys, [matrix.fidelity]) flattened, in file order.
void collect_axes(const toml::table& table, const std::string& path_prefix, const std::string& spelled_prefix,
                  const std::vector<std::string>& toml_keys, std::vector<AxisEntry>& axes) {
  for (const auto& [key, node] : table) {
    const std::string name(key.str());
    std::vector<std::string> keys_here = toml_keys;
    keys_here.push_back(name);
    const bool quoted = name.find('.') != std::string::npos || name.empty();
    const std::string path = path_prefix.empty() ? name : fmt::format("{}.{}", path_prefix, name);
    const std::string written = quoted ? fmt::format("\"{}\"", name) : name;
    const std::string spelled = spelled_prefix.empty() ? written : fmt::format("{}.{}", spelled_prefix, written);
    if (const toml::table* sub = node.as_table()) {
      collect_axes(*sub, path, spelled, keys_here, axes);
      continue;
    }
    AxisEntry axis;
    axis.path = path;
    axis.spelled = spelled;
    axis.toml_keys = std::move(keys_here);
    axis.key_position = key.source().begin.line != 0 ? position_of(key.source()) : position_of(node.source());
    axis.node = &node;
    axes.push_back(std::move(axis));
  }
}

bool is_case_parameter(std::string_view path) {
  const auto& keys = case_parameter_keys();
  return std::find(keys.begin(), keys.end(), path) != keys.end();
}

/// The case keys inside table `path` ("fidelity" → "fidelity.preset", ...).
std::vector<std::string> parameters_under(std::string_view path) {
  std::vector<std::string> inside;
  for (const std::string& key : case_parameter_keys())
    if (key.size() > path.size() && key.starts_with(path) && key[path.size()] == '.') inside.push_back(key);
  return inside;
}

/// Equal for two values an axis must not list both: numbers by value (1 and 1.0 alike), others
/// by type and text.
std::string comparable_text(const toml::node& value) {
  if (value.is_number()) return fmt::format("number {}", value.value<double>().value_or(0.0));
  return fmt::format("{} {}", type_name(value), value_text(value));
}

void check_axis(AxisEntry& axis, const toml::table* base, std::string_view source_name, StudyErrors& errors) {
  const std::string key = fmt::format("matrix.{}", axis.spelled);
  const auto& outputs_only = case_output_only_keys();
  if (std::find(outputs_only.begin(), outputs_only.end(), axis.path) != outputs_only.end()) {
    errors.error(axis.key_position,
                 fmt::format("{} = {}: {} changes no physics parameter, so an axis over it would run the same test "
                             "several times; set it in [base]",
                             key, shown_text(*axis.node), axis.path));
    return;
  }
  if (!is_case_parameter(axis.path)) {
    const std::vector<std::string> inside = parameters_under(axis.path);
    if (!inside.empty()) {
      errors.error(axis.key_position,
                   fmt::format("{} = {}: {} is a table of case parameters, not one; make an axis of one of its keys: "
                               "\"{}\"",
                               key, shown_text(*axis.node), axis.path, fmt::join(inside, "\", \"")));
      return;
    }
    std::string hint = did_you_mean(axis.path, case_parameter_keys());
    if (hint.empty()) hint = "; the case parameters are the keys of a case file (docs/case-file.md)";
    errors.error(axis.key_position,
                 fmt::format("{} = {}: {} is not a case parameter{}", key, shown_text(*axis.node), axis.path, hint));
    return;
  }
  const auto* values = axis.node->as_array();
  if (!values) {
    errors.bad_value(*axis.node, key,
                     fmt::format("an axis is a list of the values the parameter takes, found {}; write {} = [{}], "
                                 "or set the parameter in [base]",
                                 type_name(*axis.node), axis.spelled, shown_text(*axis.node)));
    return;
  }
  if (values->empty()) {
    errors.bad_value(*axis.node, key, "an axis must list at least one value (an empty axis makes no cases)");
    return;
  }
  if (base) {
    if (const toml::node_view<const toml::node> in_base = toml::at_path(*base, axis.path); in_base && in_base.node()) {
      errors.bad_value(
          *axis.node, key,
          fmt::format("{} is also set in [base] (base.{} = {} at {}); keep one of them", axis.path, axis.path,
                      shown_text(*in_base.node()), position_text(source_name, position_of(in_base.node()->source()))));
      return;
    }
  }
  if (values->size() > kMaximumStudyCases) {
    errors.bad_value(*axis.node, key,
                     fmt::format("an axis of {} values makes more than {} cases; split the study", values->size(),
                                 kMaximumStudyCases));
    return;
  }
  bool distinct = true;
  std::map<std::string, std::size_t> first_of_value;  // by comparable_text: linear in the axis, not quadratic
  for (std::size_t k = 0; k < values->size(); ++k) {
    const auto [first, inserted] = first_of_value.emplace(comparable_text(*values->get(k)), k);
    if (inserted) continue;
    errors.bad_value(*values->get(k), fmt::format("{}[{}]", key, k),
                     fmt::format("repeats {}[{}]; every value of an axis must be distinct (a repeated value "
                                 "runs the same test twice)",
                                 key, first->second));
    distinct = false;
  }
  for (const toml::node& value : *values) {
    axis.value_regions.push_back(value.source());
    axis.value_texts.push_back(value_text(value));
  }
  axis.valid = distinct;
}

// ---- case names ---------------------------------------------------------------------------------

/// Short prefixes for the usual axes: "G20" reads as Γ = 20 J/m², "p300" as σc = 300 kPa.
std::string name_prefix(std::string_view path) {
  static const std::map<std::string_view, std::string_view> kPrefixes{
      {"bond_strength", "G"},
      {"confining_pressure_kpa", "p"},
      {"confining_pressure", "p"},
      {"seed", "s"},
      {"material.young_modulus", "E"},
      {"fidelity.particle_count", "n"},
      {"fidelity.shear_strain_rate", "rate"},
      {"fidelity.time_step_factor", "c"},
      {"fidelity.shear_time_step_factor", "cs"},
      {"fidelity.final_axial_strain", "ea"},
  };
  if (const auto found = kPrefixes.find(path); found != kPrefixes.end()) return std::string(found->second);
  const std::size_t dot = path.rfind('.');
  return std::string(dot == std::string_view::npos ? path : path.substr(dot + 1));
}

/// The part of a case name that one axis value contributes.
std::string name_part(const AxisEntry& axis, std::size_t value_index) {
  const toml::node& value = *axis.node->as_array()->get(value_index);
  if (const auto* text = value.as_string()) return text->get();
  if (value.is_array() || value.is_table()) return fmt::format("{}_v{}", name_prefix(axis.path), value_index + 1);
  if (axis.path == "confining_pressure") {  // named in kPa like its sibling confining_pressure_kpa
    if (const std::optional<double> pascals = value.value<double>()) return fmt::format("p{}", *pascals / 1e3);
  }
  return name_prefix(axis.path) + value_text(value);
}

// ---- one case -----------------------------------------------------------------------------------

struct MergedCase {
  toml::table table;  ///< [base] with the case's axis values in it
  /// Tables [base] lacked and an axis value created ("psd" → index of the axis): they have no
  /// position of their own, so errors about them point at the axis.
  std::map<std::string, std::size_t> created_tables;
};

/// [base] with the case's axis values in it. From `fresh_document`, a parse of its own, the values
/// are moved, which keeps their source positions so that errors point at the matrix; without one,
/// [base] and the values are copied from the study's parse, quickly but without positions (toml++
/// copies no source regions).
MergedCase merged_case_table(const toml::table* base, const std::vector<const AxisEntry*>& axes,
                             const std::vector<std::size_t>& indices, toml::table* fresh_document) {
  MergedCase merged;
  toml::table* matrix = nullptr;
  if (fresh_document) {
    if (toml::table* fresh_base = (*fresh_document)["base"].as_table()) merged.table = std::move(*fresh_base);
    matrix = (*fresh_document)["matrix"].as_table();
  } else if (base) {
    merged.table = *base;
  }
  for (std::size_t a = 0; a < axes.size(); ++a) {
    toml::node* fresh_value = nullptr;
    if (matrix) {
      toml::node* axis_value = matrix;
      for (const std::string& key : axes[a]->toml_keys) axis_value = axis_value->as_table()->get(key);
      fresh_value = axis_value->as_array()->get(indices[a]);
    }
    toml::table* target = &merged.table;
    std::string_view rest = axes[a]->path;
    std::string table_path;
    for (std::size_t dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
      const std::string_view part = rest.substr(0, dot);
      table_path += table_path.empty() ? std::string(part) : fmt::format(".{}", part);
      if (!target->contains(part)) {
        target->insert(part, toml::table{});
        merged.created_tables.emplace(table_path, a);
      }
      target = target->get_as<toml::table>(part);
      rest = rest.substr(dot + 1);
      if (!target) break;  // [base] has a non-table there; the case validation reports it
    }
    if (!target) continue;
    if (fresh_value)
      target->insert_or_assign(rest, std::move(*fresh_value));
    else
      axes[a]->node->as_array()->get(indices[a])->visit([&](const auto& value) {
        target->insert_or_assign(rest, value);
      });
  }
  return merged;
}

/// Replaces every occurrence of the dotted key `from` in `text` that is a whole key (not followed
/// by more of a key, as "base.confining_pressure" is in "base.confining_pressure_kpa").
void replace_whole_key(std::string& text, const std::string& from, const std::string& to) {
  const auto continues_key = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.'; };
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at)) {
    const bool starts_key = at == 0 || !continues_key(text[at - 1]);
    const bool ends_key = at + from.size() == text.size() || !continues_key(text[at + from.size()]) ||
                          (text[at + from.size()] == '.' &&
                           (at + from.size() + 1 == text.size() || !continues_key(text[at + from.size() + 1])));
    if (starts_key && ends_key) {
      text.replace(at, from.size(), to);
      at += to.size();
    } else {
      at += from.size();
    }
  }
}

bool contains_position(const toml::source_region& region, Position where) {
  return region.begin.line != 0 && Position{region.begin.line, region.begin.column} <= where &&
         where <= Position{region.end.line, region.end.column};
}

/// Validates one case of the product; its errors go to `errors`, with keys of axis values renamed
/// from base.<key> to matrix.<key>[index].
std::optional<CaseDescription> validate_case(std::string_view text, const toml::table* base,
                                             std::string_view source_name, const std::vector<const AxisEntry*>& axes,
                                             const std::vector<std::size_t>& indices, const std::string& case_name,
                                             StudyErrors& errors) {
  CaseDescription description;
  try {  // the usual case, linear in the study's size: a copy of the parse
    apply_case_table(merged_case_table(base, axes, indices, nullptr).table, description, source_name, "base");
    description.name = case_name;
    return description;
  } catch (const CaseFileError&) {
  }
  // A case with problems is read again from a parse of its own, for the positions of its errors;
  // beyond a few such cases (the message shows only the first lines) they are only counted.
  if (!errors.locate_another_case()) {
    errors.count_unlocated_case(case_name);
    return std::nullopt;
  }
  toml::table fresh_document = toml::parse(text, source_name);
  const MergedCase merged = merged_case_table(base, axes, indices, &fresh_document);
  description = CaseDescription{};
  try {
    apply_case_table(merged.table, description, source_name, "base");
  } catch (const CaseFileError& failure) {
    for (std::string line : failure.errors()) {
      Position where = position_in_error(line, source_name);
      bool at_axis_value = false;
      for (std::size_t a = 0; a < axes.size() && !at_axis_value; ++a) {
        if (!contains_position(axes[a]->value_regions[indices[a]], where)) continue;
        at_axis_value = true;
        const std::string prefix = position_text(source_name, where) + ": ";
        const std::string base_key = "base." + axes[a]->path;
        if (line.compare(prefix.size(), base_key.size(), base_key) == 0)
          line.replace(prefix.size(), base_key.size(), fmt::format("matrix.{}[{}]", axes[a]->spelled, indices[a]));
      }
      const std::string positionless_prefix = fmt::format("{}: [base.", source_name);
      if (where.line == 0 && line.starts_with(positionless_prefix)) {
        const std::size_t table_end = line.find(']', positionless_prefix.size());
        const auto created = table_end == std::string::npos
                                 ? merged.created_tables.end()
                                 : merged.created_tables.find(
                                       line.substr(positionless_prefix.size(), table_end - positionless_prefix.size()));
        if (created != merged.created_tables.end()) {
          const AxisEntry& axis = *axes[created->second];
          const std::size_t index = indices[created->second];
          where = position_of(axis.value_regions[index]);
          at_axis_value = true;
          line = fmt::format("{}: matrix.{}[{}] = {}: {}", position_text(source_name, where), axis.spelled, index,
                             axis.value_texts[index], line.substr(source_name.size() + 2));
        }
      }
      // Elsewhere in the message (a suggestion such as "or base.fidelity.final_axial_strain ≤ 0.3"),
      // a key that is an axis is named as the axis.
      for (const AxisEntry* axis : axes)
        replace_whole_key(line, "base." + axis->path, fmt::format("matrix.{}", axis->spelled));
      errors.add_case_error(where, std::move(line), case_name, at_axis_value);
    }
    return std::nullopt;
  }
  description.name = case_name;
  return description;
}

// ---- the analysis -------------------------------------------------------------------------------

StudyAnalysis read_analysis(const toml::node* node, std::string_view source_name, StudyErrors& errors) {
  StudyAnalysis analysis;
  if (!node) return analysis;
  const toml::table* table = node->as_table();
  if (!table) {
    errors.bad_value(*node, "analysis", fmt::format("expected a table [analysis], found {}", type_name(*node)));
    return analysis;
  }
  for (const auto& [key, value] : *table)
    if (std::find(kAnalysisKeys.begin(), kAnalysisKeys.end(), key.str()) == kAnalysisKeys.end())
      errors.error(key.source(), fmt::format("unknown key analysis.{} = {}{}", key.str(), shown_text(value),
                                             did_you_mean(key.str(), kAnalysisKeys).empty()
                                                 ? fmt::format("; the keys here are {}", fmt::join(kAnalysisKeys, ", "))
                                                 : did_you_mean(key.str(), kAnalysisKeys)));

  if (const toml::node* outputs = table->get("outputs")) {
    const auto* items = outputs->as_array();
    if (!items) {
      errors.bad_value(*outputs, "analysis.outputs",
                       fmt::format("expected an array of strings, found {}", type_name(*outputs)));
    } else if (items->empty()) {
      errors.bad_value(*outputs, "analysis.outputs",
                       fmt::format("must name at least one of \"{}\" (omit the key for all of them)",
                                   fmt::join(kAnalysisOutputNames, "\", \"")));
    } else {
      std::vector<bool> wanted(kAnalysisOutputNames.size(), false);
      bool all_good = true;
      for (std::size_t k = 0; k < items->size(); ++k) {
        const toml::node& item = *items->get(k);
        const std::string key = fmt::format("analysis.outputs[{}]", k);
        const auto* text = item.as_string();
        const auto known = text ? std::find(kAnalysisOutputNames.begin(), kAnalysisOutputNames.end(), text->get())
                                : kAnalysisOutputNames.end();
        if (known == kAnalysisOutputNames.end()) {
          const std::string hint = text ? did_you_mean(text->get(), kAnalysisOutputNames) : "";
          errors.bad_value(item, key,
                           fmt::format("must be one of \"{}\"{}", fmt::join(kAnalysisOutputNames, "\", \""), hint));
          all_good = false;
          continue;
        }
        const auto index = static_cast<std::size_t>(known - kAnalysisOutputNames.begin());
        if (wanted[index]) {
          errors.bad_value(item, key, "is listed twice");
          all_good = false;
        }
        wanted[index] = true;
      }
      if (all_good) {
        analysis.outputs.clear();
        for (std::size_t k = 0; k < wanted.size(); ++k)
          if (wanted[k]) analysis.outputs.push_back(static_cast<AnalysisOutput>(k));
      }
    }
  }

  if (const toml::node* lab = table->get("lab_peaks")) {
    const auto* text = lab->as_string();
    if (!text || text->get().empty()) {
      errors.bad_value(*lab, "analysis.lab_peaks",
                       text ? "must name a CSV file" : fmt::format("expected a file name, found {}", type_name(*lab)));
    } else {
      std::filesystem::path path(text->get());
      if (path.is_relative()) path = std::filesystem::path(source_name).parent_path() / path;
      std::ifstream in(path, std::ios::binary);
      std::ostringstream bytes;
      if (in) bytes << in.rdbuf();
      if (!in || in.bad()) {
        errors.bad_value(*lab, "analysis.lab_peaks",
                         fmt::format("cannot read {}{}: the laboratory peaks are part of the fit's key, so the file "
                                     "must exist when the study is read (a relative path is relative to the study "
                                     "file's folder)",
                                     path.string(), errno != 0 ? fmt::format(" ({})", std::strerror(errno)) : ""));
      } else {
        analysis.lab_peaks = path.lexically_normal();
        analysis.lab_peaks_sha256 = sha256_hex(bytes.str());
      }
    }
  }
  return analysis;
}

bool is_valid_study_name(std::string_view name) {
  return !name.empty() && name != "." && name != ".." && name.size() <= kMaximumCaseNameBytes &&
         std::all_of(name.begin(), name.end(), [](char c) {
           return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
                  c == '.';
         });
}

// ---- where the shears end (docs/early-stop.md) --------------------------------------------------

constexpr std::string_view kShearStopKey = "fidelity.shear_stop";

bool wants(const StudyAnalysis& analysis, AnalysisOutput output) {
  return std::find(analysis.outputs.begin(), analysis.outputs.end(), output) != analysis.outputs.end();
}

/// A study that asks for critical states must run every shear to its final strain: refuses an
/// after_peak given in [base] or in an axis, at its position.
void refuse_early_stop_with_critical_states(const toml::table* base, const std::vector<AxisEntry>& axes,
                                            const toml::table& document, StudyErrors& errors) {
  const toml::node* outputs = toml::at_path(document, "analysis.outputs").node();
  const std::string asked_by = outputs ? fmt::format("analysis.outputs = {} asks", value_text(*outputs))
                                       : std::string("analysis.outputs (omitted: every output) asks");
  const std::string why = fmt::format(
      "{} for \"critical_state\", which is measured over the end of a shear run to final_axial_strain; set "
      "\"{}\" (or omit the key), or take \"critical_state\" out of analysis.outputs",
      asked_by, to_string(ShearStop::final_strain));
  const std::string after_peak = fmt::format("\"{}\"", to_string(ShearStop::after_peak));
  if (base) {
    const toml::node* in_base = toml::at_path(*base, kShearStopKey).node();
    if (in_base && in_base->is_string() && value_text(*in_base) == after_peak)
      errors.bad_value(*in_base, fmt::format("base.{}", kShearStopKey), why);
  }
  for (const AxisEntry& axis : axes) {
    if (!axis.valid || axis.path != kShearStopKey) continue;
    for (std::size_t k = 0; k < axis.value_texts.size(); ++k)
      if (axis.value_texts[k] == after_peak)
        errors.error(axis.value_regions[k],
                     fmt::format("matrix.{}[{}] = {}: {}", axis.spelled, k, axis.value_texts[k], why));
  }
}

}  // namespace

const char* to_string(AnalysisOutput output) { return output == AnalysisOutput::peak ? "peak" : "critical_state"; }

const std::vector<std::string>& case_parameter_keys() {
  static const std::vector<std::string> keys{
      "density",
      "bond_strength",
      "confining_pressure",
      "confining_pressure_kpa",
      "seed",
      "material.young_modulus",
      "material.poisson_ratio",
      "material.density",
      "psd.diameters_mm",
      "psd.counts",
      "protocol.generation_friction",
      "protocol.shear_friction",
      "protocol.initial_solid_fraction",
      "protocol.first_pressure_kpa",
      "protocol.bonding_pressure_kpa",
      "protocol.damping_fraction",
      "protocol.damping_frequency",
      "protocol.preparation_rotation",
      "protocol.shear_record_strain",
      "protocol.gas_velocity",
      "protocol.target_void_ratio",
      "protocol.target_bonds",
      "protocol.target_void_ratio_offset",
      "protocol.targets",
      "protocol.bonded_sliding_limit",
      "fidelity.preset",
      "fidelity.particle_count",
      "fidelity.time_step_factor",
      "fidelity.shear_time_step_factor",
      "fidelity.shear_strain_rate",
      "fidelity.final_axial_strain",
      "fidelity.preparation_inertial_number",
      "fidelity.first_compression_min_steps",
      "fidelity.first_compression_max_steps",
      "fidelity.equilibration_steps",
      "fidelity.shear_stop",
  };
  return keys;
}

const std::vector<std::string>& case_output_only_keys() {
  static const std::vector<std::string> keys{"name", "protocol.snapshot_strains", "protocol.record_interval"};
  return keys;
}

namespace {

// ---- the steps of parse_study_toml --------------------------------------------------------------

toml::table parse_document(std::string_view text, std::string_view source_name) {
  try {
    return toml::parse(text, source_name);
  } catch (const toml::parse_error& error) {
    throw CaseFileError({fmt::format("{}: TOML syntax error: {}",
                                     position_text(source_name, position_of(error.source())), error.description())});
  }
}

/// The tables of the document a study is made of (null when absent or not a table).
struct StudyTables {
  const toml::table* base = nullptr;
  const toml::table* matrix = nullptr;
};

/// The top level: unknown keys, name, description, [base], [matrix] and [analysis].
StudyTables read_top_level(const toml::table& document, StudyDefinition& study, StudyErrors& errors) {
  for (const auto& [key, value] : document) {
    if (std::find(kTopLevelKeys.begin(), kTopLevelKeys.end(), key.str()) != kTopLevelKeys.end()) continue;
    std::string hint = did_you_mean(key.str(), kTopLevelKeys);
    const bool case_key = is_case_parameter(key.str()) || !parameters_under(key.str()).empty();
    if (hint.empty())
      hint = case_key ? fmt::format("; a case parameter belongs in [base] (one value) or [matrix] (a list of values)")
                      : fmt::format("; the keys of a study file are {}", fmt::join(kTopLevelKeys, ", "));
    errors.error(key.source(), fmt::format("unknown key {} = {}{}", key.str(), shown_text(value), hint));
  }
  if (const toml::node* name = document.get("name")) {
    const auto* name_text = name->as_string();
    if (!name_text)
      errors.bad_value(*name, "name", fmt::format("expected a string, found {}", type_name(*name)));
    else if (!is_valid_study_name(name_text->get()))
      errors.bad_value(*name, "name",
                       fmt::format("must be non-empty, at most {} bytes, and made of letters, digits, '-', '_' and "
                                   "'.' (it names files)",
                                   kMaximumCaseNameBytes));
    else
      study.name = name_text->get();
  }
  if (const toml::node* description = document.get("description")) {
    if (const auto* description_text = description->as_string())
      study.description = description_text->get();
    else
      errors.bad_value(*description, "description",
                       fmt::format("expected a string, found {}", type_name(*description)));
  }
  StudyTables tables;
  const toml::node* base_node = document.get("base");
  tables.base = base_node ? base_node->as_table() : nullptr;
  if (base_node && !tables.base)
    errors.bad_value(
        *base_node, "base",
        fmt::format("expected a table [base] (the layout of a case file), found {}", type_name(*base_node)));
  const toml::node* matrix_node = document.get("matrix");
  tables.matrix = matrix_node ? matrix_node->as_table() : nullptr;
  if (matrix_node && !tables.matrix)
    errors.bad_value(
        *matrix_node, "matrix",
        fmt::format("expected a table [matrix] of axes (key = [values]), found {}", type_name(*matrix_node)));
  study.analysis = read_analysis(document.get("analysis"), study.source_name, errors);
  return tables;
}

/// The axes of [matrix] in file order, each checked (a second axis for one key is refused).
std::vector<AxisEntry> read_axes(const StudyTables& tables, std::string_view source_name, StudyErrors& errors) {
  std::vector<AxisEntry> axes;
  if (tables.matrix) collect_axes(*tables.matrix, "", "", {}, axes);
  std::stable_sort(axes.begin(), axes.end(),
                   [](const AxisEntry& a, const AxisEntry& b) { return a.key_position < b.key_position; });
  std::map<std::string, std::size_t> first_axis_of;
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const auto [first, inserted] = first_axis_of.emplace(axes[a].path, a);
    if (!inserted) {
      const AxisEntry& earlier = axes[first->second];
      errors.error(axes[a].key_position,
                   fmt::format("matrix.{} = {}: a second axis for {} (the first, matrix.{}, is at {}); give each "
                               "parameter one axis",
                               axes[a].spelled, shown_text(*axes[a].node), axes[a].path, earlier.spelled,
                               position_text(source_name, earlier.key_position)));
      continue;
    }
    check_axis(axes[a], tables.base, source_name, errors);
  }
  return axes;
}

/// True when [base] or an axis sets `key`.
bool provided(const StudyTables& tables, const std::vector<AxisEntry>& axes, std::string_view key) {
  return (tables.base && toml::at_path(*tables.base, key).node() != nullptr) ||
         std::any_of(axes.begin(), axes.end(), [&](const AxisEntry& axis) { return axis.path == key; });
}

/// Keys a case file requires must come from [base] or an axis.
void require_case_keys(const StudyTables& tables, const std::vector<AxisEntry>& axes, StudyErrors& errors) {
  const Position study_start = tables.base ? position_of(tables.base->source()) : Position{1, 1};
  for (const std::string_view required : {"density", "bond_strength"})
    if (!provided(tables, axes, required))
      errors.error(study_start, fmt::format("missing key {}: every case needs it; set base.{} or give an axis "
                                            "matrix.{} = [...]",
                                            required, required, required));
  if (!provided(tables, axes, "confining_pressure") && !provided(tables, axes, "confining_pressure_kpa"))
    errors.error(study_start,
                 "missing key confining_pressure_kpa (kPa) or confining_pressure (Pa): every case needs one; set it "
                 "in [base] or give an axis such as matrix.confining_pressure_kpa = [100, 300]");
}

Position matrix_position(const StudyTables& tables) {
  return tables.matrix ? position_of(tables.matrix->source()) : Position{1, 1};
}

/// The valid axes, whose product makes the cases; refuses (at once) a product beyond
/// kMaximumStudyCases. Sets `case_count`.
std::vector<const AxisEntry*> product_axes(const std::vector<AxisEntry>& axes, const StudyTables& tables,
                                           StudyErrors& errors, std::size_t& case_count) {
  std::vector<const AxisEntry*> valid_axes;
  case_count = 1;
  for (const AxisEntry& axis : axes) {
    if (!axis.valid) continue;
    valid_axes.push_back(&axis);
    case_count *= axis.value_texts.size();
    if (case_count > kMaximumStudyCases) break;
  }
  if (case_count > kMaximumStudyCases) {
    errors.error(matrix_position(tables),
                 fmt::format("the matrix makes more than {} cases; split the study", kMaximumStudyCases));
    errors.raise(0);
  }
  return valid_axes;
}

/// The Cartesian product, first axis slowest: each case named from its axis values and validated.
void expand_cases(StudyDefinition& study, const StudyTables& tables, const std::vector<const AxisEntry*>& valid_axes,
                  std::size_t case_count, StudyErrors& errors) {
  for (const AxisEntry* axis : valid_axes) study.axes.push_back({axis->path, axis->value_texts});
  std::string base_name;
  if (tables.base)
    if (const auto* name = tables.base->get_as<std::string>("name")) base_name = name->get();
  std::map<std::string, std::size_t> case_by_name;
  std::vector<std::size_t> indices(valid_axes.size(), 0);
  for (std::size_t c = 0; c < case_count; ++c) {
    std::vector<std::string> parts;
    if (!base_name.empty()) parts.push_back(base_name);
    std::vector<AxisValue> coordinates;
    for (std::size_t a = 0; a < valid_axes.size(); ++a) {
      coordinates.push_back(
          {valid_axes[a]->path, valid_axes[a]->value_texts[indices[a]], name_part(*valid_axes[a], indices[a])});
      parts.push_back(coordinates.back().name_part);
    }
    const std::string name = parts.empty() ? study.name : fmt::format("{}", fmt::join(parts, "-"));
    if (std::optional<CaseDescription> description =
            validate_case(study.source_text, tables.base, study.source_name, valid_axes, indices, name, errors)) {
      if (const std::string problem = case_name_problem(name); !problem.empty())
        errors.add_case_error(
            matrix_position(tables),
            fmt::format(
                "{}: the case name {} (base.name and the axis values, joined by '-') {}",
                position_text(study.source_name, matrix_position(tables)),
                name.size() > toml_text::kShownValueBytes ? name.substr(0, toml_text::kShownValueBytes) + "…" : name,
                problem),
            name, false);
      else if (!case_by_name.emplace(name, study.cases.size()).second)
        errors.error(matrix_position(tables),
                     fmt::format("two cases are named {}; change a value so that the names differ", name));
      study.cases.push_back({name, std::move(*description), std::move(coordinates)});
    }
    for (std::size_t a = valid_axes.size(); a-- > 0;) {  // odometer: the last axis varies fastest
      if (++indices[a] < valid_axes[a]->value_texts.size()) break;
      indices[a] = 0;
    }
  }
}

/// Where the shears end: a study that needs no critical state stops each shear once its peak is
/// confirmed, unless it says otherwise (docs/study-file.md, docs/early-stop.md).
void choose_shear_stop(StudyDefinition& study, const StudyTables& tables, const std::vector<AxisEntry>& axes,
                       const toml::table& document, StudyErrors& errors) {
  if (wants(study.analysis, AnalysisOutput::critical_state)) {
    refuse_early_stop_with_critical_states(tables.base, axes, document, errors);
  } else if (!provided(tables, axes, kShearStopKey)) {
    for (StudyCase& study_case : study.cases) study_case.description.fidelity.shear_stop = ShearStop::after_peak;
  }
}

/// Two cases that are the same test would be run, and cached, twice.
void refuse_repeated_tests(const StudyDefinition& study, const StudyTables& tables, StudyErrors& errors) {
  std::map<std::string, std::size_t> case_by_physics;
  for (std::size_t c = 0; c < study.cases.size(); ++c) {
    const auto [found, inserted] = case_by_physics.emplace(study.cases[c].description.case_canonical_text(), c);
    if (inserted) continue;
    const StudyCase& first = study.cases[found->second];
    const StudyCase& again = study.cases[c];
    std::vector<std::string> differences;
    for (std::size_t a = 0; a < again.axis_values.size(); ++a) {
      if (again.axis_values[a].value == first.axis_values[a].value) continue;
      differences.push_back(fmt::format("{} = {} against {}", again.axis_values[a].key, again.axis_values[a].value,
                                        first.axis_values[a].value));
    }
    errors.error(matrix_position(tables),
                 fmt::format("cases {} and {} are the same test: they differ only in {}, which changes no "
                             "physics parameter here (e.g. knobs set in [base] override a fidelity preset); "
                             "the test would run twice",
                             first.name, again.name, fmt::join(differences, ", ")));
  }
}

}  // namespace

StudyDefinition parse_study_toml(std::string_view text, std::string_view source_name) {
  const toml::table document = parse_document(text, source_name);
  StudyErrors errors(source_name);
  StudyDefinition study;
  study.source_name = std::string(source_name);
  study.source_text = std::string(text);
  study.name = std::filesystem::path(source_name).stem().string();
  const StudyTables tables = read_top_level(document, study, errors);
  const std::vector<AxisEntry> axes = read_axes(tables, source_name, errors);
  require_case_keys(tables, axes, errors);
  std::size_t case_count = 0;
  const std::vector<const AxisEntry*> valid_axes = product_axes(axes, tables, errors, case_count);
  expand_cases(study, tables, valid_axes, case_count, errors);
  choose_shear_stop(study, tables, axes, document, errors);
  refuse_repeated_tests(study, tables, errors);
  if (!errors.empty()) errors.raise(case_count);
  return study;
}

StudyDefinition read_study_file(const std::filesystem::path& path) {
  std::error_code ignored;
  if (std::filesystem::is_directory(path, ignored))
    throw CaseFileError({fmt::format("{}: is a folder, not a study file", path.string())});
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw CaseFileError({fmt::format("{}: cannot open the study file: {}", path.string(), std::strerror(errno))});
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw CaseFileError({fmt::format("{}: cannot read the study file", path.string())});
  return parse_study_toml(text.str(), path.string());
}

}  // namespace triax
