#pragma once
// The HDF5 file of one triaxial case, laid out by H5MD 1.1 (docs/output-format.md):
//   /h5md                       version [1,1], author, creator, modules/units
//   /parameters                 the case parameters, as typed attributes; units in /parameters/units
//   /observables/<name>         the time series of docs/model.md#protocol (step, time, value), and stage codes
//   /particles/all              snapshots: position, velocity, radius, id, box/edges
//   /connectivity/{bonds,contacts}  per snapshot: intact bonds, contacts and their forces (H5MD connectivity)
//   /bonds/breaks               one row per broken cement bond
// plus XDMF side files beside it, so that ParaView opens the snapshots: <name>.xdmf, and with the
// time in axial strain <name>-strain.xdmf, -cell.xdmf, -bonds.xdmf, -contacts.xdmf.
//
// Rows of the time series and of the break log are buffered and written every `rows_per_write`
// rows and at flush(); every write ends with H5Fflush, so what was written survives a kill -9.
// Thread safety: different CaseOutput objects may be used from different threads at once (every
// HDF5 call holds hdf5::library_mutex()); one object is not to be shared between threads.
#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "engine/contact/bond_break.h"
#include "engine/core/vec3.h"
#include "engine/io/output_file_error.h"
#include "engine/particles/contact_network.h"

namespace triax {

struct Packing;

/// Every failure names the file and what was being done.
using CaseOutputError = OutputFileError;

struct CaseOutputOptions {
  std::string author = "unknown";           ///< /h5md/author name (H5MD: the person responsible)
  std::string creator_version = "unknown";  ///< /h5md/creator version (the creator name is "triax")
  std::size_t rows_per_write = 64;          ///< time-series and break rows buffered between writes
  bool overwrite = false;                   ///< replace an existing file; otherwise create() refuses
};

/// A column of the observables time series, stored as /observables/<name>/value.
struct SeriesColumn {
  std::string name;
  std::string unit;  ///< H5MD unit string ("Pa", "J", "m s-1"); empty when dimensionless
};

using ParameterValue = std::variant<std::string, double, std::int64_t>;

namespace detail {
struct CaseFile;
}

/// The observables table of a case: declared columns plus a stage label per row.
class TimeSeries {
 public:
  TimeSeries(const TimeSeries&) = delete;
  TimeSeries& operator=(const TimeSeries&) = delete;

  /// Declares the columns once (e.g. axial_strain, sigma_x [Pa], ...; "stage" is implicit). On a
  /// reopened file, declaring the same columns again is accepted, different ones are refused.
  void declare(const std::vector<SeriesColumn>& columns);
  [[nodiscard]] bool declared() const;
  [[nodiscard]] const std::vector<SeriesColumn>& columns() const;

  /// One row: `values` in the declared column order. Steps must not decrease (H5MD).
  void append(std::int64_t step, double time, std::string_view stage, std::span<const double> values);
  void append(std::int64_t step, double time, std::string_view stage, std::initializer_list<double> values) {
    append(step, time, stage, std::span<const double>(values.begin(), values.size()));
  }

  /// Rows in the file plus rows still buffered.
  [[nodiscard]] std::size_t rows() const;
  /// Stage labels by code: row stage code k means stage_names()[k].
  [[nodiscard]] const std::vector<std::string>& stage_names() const;
  /// Writes buffered rows and flushes the file.
  void flush();

 private:
  friend struct detail::CaseFile;
  explicit TimeSeries(detail::CaseFile& file) : file_(&file) {}
  detail::CaseFile* file_;
};

class CaseOutput {
 public:
  /// A new file with the H5MD skeleton; an error if it exists, unless options.overwrite.
  static CaseOutput create(const std::filesystem::path& path, const CaseOutputOptions& options = {});
  /// An existing file, to append to (a resumed run). Datasets of unequal length, as a kill in the
  /// middle of a write can leave them, are cut to their common length.
  static CaseOutput open_for_append(const std::filesystem::path& path, std::size_t rows_per_write = 64);

  CaseOutput(CaseOutput&& other) noexcept;
  CaseOutput& operator=(CaseOutput&& other) noexcept;
  CaseOutput(const CaseOutput&) = delete;
  CaseOutput& operator=(const CaseOutput&) = delete;
  /// Writes what is buffered and closes the file; reports a failure on stderr (use close() to get
  /// it as an exception).
  ~CaseOutput();

  /// Attributes of /parameters, written at once; a name set again is replaced.
  void set_parameter(std::string_view name, std::string_view value);
  void set_parameter(std::string_view name, double value);
  void set_parameter(std::string_view name, std::int64_t value);
  template <std::integral Integer>
  requires(!std::same_as<Integer, std::int64_t>) void set_parameter(std::string_view name, Integer value) {
    set_parameter(name, static_cast<std::int64_t>(value));
  }
  /// An array parameter (the PSD's diameters and counts).
  void set_parameter(std::string_view name, std::span<const double> values);
  void set_parameter(std::string_view name, std::span<const std::int64_t> values);
  /// The unit of parameter `name` (H5MD unit string, ASCII), as attribute `name` of /parameters/units.
  void set_parameter_unit(std::string_view name, std::string_view unit);
  /// The unit of parameter `name`, '' when dimensionless or unset.
  [[nodiscard]] std::string parameter_unit(std::string_view name) const;
  /// A scalar parameter (string, integer or float); an array parameter reads with parameter_numbers.
  [[nodiscard]] std::optional<ParameterValue> parameter(std::string_view name) const;
  /// Every element of a numeric parameter (scalar or array), as doubles; empty when absent.
  [[nodiscard]] std::vector<double> parameter_numbers(std::string_view name) const;
  [[nodiscard]] std::vector<std::string> parameter_names() const;

  TimeSeries& series();

  /// A snapshot of every particle: positions (m) as given (wrapped into the cell), velocities (m/s;
  /// empty = at rest), radii (m), cell edges Lx Ly Lz (m), the bonds and contacts of that state
  /// as /connectivity rows (none when `network` is null) and the cell edges each particle has
  /// crossed (H5MD image; empty = none). The particle count is fixed by the first snapshot.
  /// Rewrites the XDMF side file.
  void append_snapshot(std::int64_t step, double time, std::span<const Vec3> positions,
                       std::span<const Vec3> velocities, std::span<const double> radii, const Vec3& box_edges,
                       const ContactNetwork* network = nullptr,
                       std::span<const std::array<std::int32_t, 3>> images = {});
  void append_snapshot(std::int64_t step, double time, const Packing& packing, const ContactNetwork* network = nullptr);
  [[nodiscard]] std::size_t snapshots() const;

  void append_break(const BondBreak& bond_break);
  /// Breaks in the file plus breaks still buffered.
  [[nodiscard]] std::size_t breaks() const;

  /// Drops every row (time series, snapshots, breaks) whose step is > `step`, and the time-series
  /// rows of step `step` itself past the first `series_rows_at_step`: a run resumed from a
  /// checkpoint at step S, taken when it had recorded N rows of step S, calls truncate_after(S, N)
  /// before appending.
  void truncate_after(std::int64_t step, std::size_t series_rows_at_step = std::numeric_limits<std::size_t>::max());

  /// Writes buffered rows and pushes the file to the operating system (H5Fflush).
  void flush();
  /// flush() and close; the object is unusable afterwards.
  void close();

  [[nodiscard]] const std::filesystem::path& path() const;
  /// <name>.xdmf beside the HDF5 file; present once a snapshot is written.
  [[nodiscard]] std::filesystem::path xdmf_path() const;

 private:
  explicit CaseOutput(std::unique_ptr<detail::CaseFile> file);
  detail::CaseFile& file() const;
  std::unique_ptr<detail::CaseFile> file_;
};

/// Writes a case's canonical text (key=value lines, docs/output-format.md) as typed /parameters:
/// integers as int64, other numbers as float64, anything else as a string, each with its SI unit
/// in /parameters/units; the repeated `psd=diameter:count` lines become two arrays,
/// psd_diameter (m) and psd_count, one element per class.
void write_canonical_parameters(CaseOutput& output, std::string_view canonical_text);

/// The SI unit (H5MD unit string) of a canonical-text key, '' when dimensionless.
std::string canonical_parameter_unit(std::string_view key);

}  // namespace triax
