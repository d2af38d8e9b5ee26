#pragma once
// Study files: a matrix of triaxial tests in TOML (docs/study-file.md). A `[base]` case table (the
// layout of a case file) and a `[matrix]` of axes, whose Cartesian product is the list of cases;
// every case is validated by the rules of a case file before anything runs, and every error names
// the file, line:column, the key and the value (triax::CaseFileError, as for case files).
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "engine/protocol/case_description.h"

namespace triax {

/// What the study's analysis needs from each case (docs/model.md#analysis). A study that needs no critical
/// state stops its shears once their peak is confirmed: parse_study_toml gives its cases
/// fidelity.shear_stop = after_peak unless the study sets that key (docs/early-stop.md).
enum class AnalysisOutput { peak, critical_state };

/// "peak" or "critical_state", as in the study file
const char* to_string(AnalysisOutput output);

/// One axis of the matrix: a case parameter and the values it takes, in file order.
struct StudyAxis {
  std::string key;                  ///< dotted case key, e.g. "fidelity.particle_count"
  std::vector<std::string> values;  ///< each value as TOML text: "\"loose\"", "300", "0.0001"
};

/// The coordinate of a case along one axis.
struct AxisValue {
  std::string key;        ///< dotted case key of the axis
  std::string value;      ///< the value as TOML text
  std::string name_part;  ///< what it adds to the case name: "loose", "p300", "G20"
};

struct StudyCase {
  std::string name;                    ///< from the axis values, e.g. "loose-p300-G20"; a label only
  CaseDescription description;         ///< description.name == name
  std::vector<AxisValue> axis_values;  ///< one per axis, in axis order
};

struct StudyAnalysis {
  /// Distinct, in the order of enum AnalysisOutput; default: all of them.
  std::vector<AnalysisOutput> outputs{AnalysisOutput::peak, AnalysisOutput::critical_state};
  std::filesystem::path lab_peaks;  ///< CSV of laboratory peak states, resolved; empty: none
  std::string lab_peaks_sha256;     ///< hex SHA-256 of that file's bytes, read at validation
};

struct StudyDefinition {
  std::string name;              ///< label of the study (default: the file stem); not part of any key
  std::string description;       ///< free text
  std::string source_name;       ///< file name used in errors
  std::string source_text;       ///< the study file as read
  std::vector<StudyAxis> axes;   ///< in file order
  std::vector<StudyCase> cases;  ///< the Cartesian product: the first axis varies slowest
  StudyAnalysis analysis;
};

/// Reads and validates a study file; throws CaseFileError (also when the file cannot be read).
StudyDefinition read_study_file(const std::filesystem::path& path);

/// Parses and validates the text of a study file; `source_name` is the file name used in errors,
/// and relative paths in it (analysis.lab_peaks) are relative to its folder. Throws CaseFileError
/// listing every problem, in file order.
StudyDefinition parse_study_toml(std::string_view text, std::string_view source_name);

/// The dotted keys of a case table that a matrix axis may vary: every key of the case-file layout
/// (docs/case-file.md) except `name`, `protocol.snapshot_strains` and `protocol.record_interval`,
/// which change no physics (an axis over them would run the same test several times).
const std::vector<std::string>& case_parameter_keys();

/// The keys of the case-file layout that are recorded but change no physics.
const std::vector<std::string>& case_output_only_keys();

/// Cases of one matrix beyond which a study file is refused (a typo like a 10⁶-value axis should
/// not allocate millions of descriptions before telling anyone).
inline constexpr std::size_t kMaximumStudyCases = 100000;

}  // namespace triax
