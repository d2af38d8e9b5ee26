#include "engine/io/case_output.h"
#include "engine/protocol/canonical_text.h"

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>

#include <fmt/format.h>

#include "engine/io/hdf5_support.h"
#include "engine/io/xdmf_particles.h"
#include "engine/particles/packing.h"

namespace triax {
namespace detail {
namespace {

using hdf5::Handle;

constexpr std::int64_t no_step = std::numeric_limits<std::int64_t>::min();
constexpr const char* stage_element = "stage";

constexpr const char* position_value_path = "/particles/all/position/value";
constexpr const char* velocity_value_path = "/particles/all/velocity/value";
constexpr const char* radius_value_path = "/particles/all/radius/value";
constexpr const char* id_value_path = "/particles/all/id/value";

struct BreakColumn {
  const char* name;
  const char* unit;
  bool integer;
};
// Order fixes the file's column order and the fields read in break_integer/break_real.
constexpr std::array<BreakColumn, 8> break_columns{{{"step", "", true},
                                                    {"time", "s", false},
                                                    {"axial_strain", "", false},
                                                    {"particle_i", "", true},
                                                    {"particle_j", "", true},
                                                    {"normal_force_N", "N", false},
                                                    {"tangential_force_N", "N", false},
                                                    {"overlap_m", "m", false}}};

std::int64_t break_integer(const BondBreak& b, std::size_t column) {
  switch (column) {
    case 0:
      return b.step;
    case 3:
      return b.particle_i;
    default:
      return b.particle_j;
  }
}

double break_real(const BondBreak& b, std::size_t column) {
  switch (column) {
    case 1:
      return b.time;
    case 2:
      return b.axial_strain;
    case 5:
      return b.normal_force;
    case 6:
      return b.tangential_force;
    default:
      return b.overlap;
  }
}

void write_unit(const hdf5::Context& ctx, hid_t dataset, std::string_view unit) {
  if (!unit.empty()) hdf5::write_ascii_attribute(ctx, dataset, "unit", unit);  // H5MD 1.1: ASCII
}

/// Cuts the datasets of one table to their common row count, which it returns.
hsize_t common_rows(const hdf5::Context& ctx, std::span<const hid_t> datasets) {
  hsize_t rows = std::numeric_limits<hsize_t>::max();
  for (hid_t dataset : datasets) rows = std::min(rows, hdf5::row_count(ctx, dataset));
  for (hid_t dataset : datasets) hdf5::resize_rows(ctx, dataset, rows);
  return rows;
}

/// Rows of a non-decreasing step column with step <= `last_kept`.
hsize_t rows_through(const hdf5::Context& ctx, hid_t step_dataset, std::int64_t last_kept,
                     std::int64_t& last_step_out) {
  const auto steps = hdf5::read_int64_column(ctx, step_dataset);
  const auto end = std::upper_bound(steps.begin(), steps.end(), last_kept);
  last_step_out = end == steps.begin() ? no_step : *(end - 1);
  return static_cast<hsize_t>(end - steps.begin());
}

std::int64_t last_step_of(const hdf5::Context& ctx, hid_t step_dataset) {
  const auto steps = hdf5::read_int64_column(ctx, step_dataset);
  return steps.empty() ? no_step : steps.back();
}

void check_column_name(const hdf5::Context& ctx, const std::string& name) {
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos)
    ctx.fail(fmt::format("time-series column name '{}' is not usable as an HDF5 group name", name));
  if (name == stage_element)
    ctx.fail("time-series column 'stage' is reserved: the stage is the label passed with each row");
}

std::string describe(const std::vector<SeriesColumn>& columns) {
  std::string out;
  for (const auto& c : columns)
    out += fmt::format("{}{}{}", out.empty() ? "" : ", ", c.name, c.unit.empty() ? "" : " [" + c.unit + "]");
  return out;
}

}  // namespace

struct SeriesState {
  bool declared = false;
  std::vector<SeriesColumn> columns;
  Handle step, time, stage;    // /observables/stage/{step,time,value}; step, time hard-linked into every column
  std::vector<Handle> values;  // /observables/<column>/value
  std::vector<std::string> stage_names;
  bool stage_names_changed = false;
  hsize_t rows_in_file = 0;
  std::int64_t last_step = no_step;
  std::vector<std::int64_t> buffered_steps;
  std::vector<double> buffered_times;
  std::vector<std::int32_t> buffered_stages;
  std::vector<double> buffered_values;  // row-major: buffered rows × columns
};

/// /connectivity/<name>: the pairs of each snapshot, padded rows ([snapshots][pairs][2], −1 beyond count).
struct PairTable {
  Handle value, image, count, normal_force, tangential_force;  // the forces for contacts only
  std::vector<std::int64_t> counts;
  [[nodiscard]] std::vector<hid_t> datasets() const {
    std::vector<hid_t> out{value.get(), image.get(), count.get()};
    if (normal_force) out.insert(out.end(), {normal_force.get(), tangential_force.get()});
    return out;
  }
};

struct SnapshotState {
  hsize_t particles = 0;  // 0 until the first snapshot creates the datasets
  Handle step, time, position, velocity, radius, id, image, edges;
  PairTable bonds, contacts;
  std::vector<std::int64_t> steps;
  std::vector<double> times;
};

struct BreakState {
  std::array<Handle, break_columns.size()> columns;
  hsize_t rows_in_file = 0;
  std::int64_t last_step = no_step;
  std::vector<BondBreak> buffered;
};

/// The open file and its state. Every member function expects the caller to hold hdf5::Lock.
struct CaseFile {
  CaseFile(std::filesystem::path path_, std::size_t rows_per_write_)
      : path(std::move(path_)), ctx(path.string()), rows_per_write(std::max<std::size_t>(rows_per_write_, 1)) {}
  CaseFile(const CaseFile&) = delete;
  CaseFile& operator=(const CaseFile&) = delete;
  /// A file that no longer flushes (a full disk) is closed into memory, so that its handles close
  /// and HDF5 lets go of it; the file on disk keeps its last flush, and a resumed run checks it.
  ~CaseFile() {
    if (file) hdf5::divert_if_unwritable(file.get());
  }

  std::filesystem::path path;
  hdf5::Context ctx;
  std::size_t rows_per_write;
  // Declared first so that it closes last.
  Handle file;
  Handle parameters, observables, particles_all, box, breaks_group;
  SeriesState series_state;
  SnapshotState snapshots;
  BreakState breaks;
  TimeSeries series{*this};

  [[nodiscard]] std::filesystem::path xdmf_path() const {
    std::filesystem::path p = path;
    return p.replace_extension(".xdmf");
  }
  [[nodiscard]] std::filesystem::path strain_xdmf_path() const { return side_path("-strain.xdmf"); }
  [[nodiscard]] std::filesystem::path side_path(std::string_view suffix) const {
    return path.parent_path() / (path.stem().string() + std::string(suffix));
  }
  /// Every XDMF side file: <name>.xdmf (time in s), and the shear's, time = εa: the particles, the
  /// cell, the bonds and the contacts.
  [[nodiscard]] std::vector<std::filesystem::path> xdmf_paths() const {
    return {xdmf_path(), strain_xdmf_path(), side_path("-cell.xdmf"), side_path("-bonds.xdmf"),
            side_path("-contacts.xdmf")};
  }
  void remove_xdmf_files(std::size_t from = 0) const {
    const std::vector<std::filesystem::path> paths = xdmf_paths();
    for (std::size_t k = from; k < paths.size(); ++k) {
      std::error_code ignored;
      std::filesystem::remove(paths[k], ignored);
    }
  }

  /// The axial strain at each snapshot, interpolated in step between the observables rows around
  /// it (exact at a constant strain rate); empty when the series has no axial_strain column.
  [[nodiscard]] std::vector<double> snapshot_axial_strains() const {
    const SeriesState& s = series_state;
    std::size_t column = s.columns.size();
    for (std::size_t k = 0; k < s.columns.size(); ++k)
      if (s.columns[k].name == "axial_strain") column = k;
    if (!s.declared || column == s.columns.size()) return {};
    std::vector<std::int64_t> steps;
    std::vector<double> strains;
    if (s.rows_in_file > 0) {
      steps = hdf5::read_int64_column(ctx, s.step.get());
      strains = hdf5::read_double_column(ctx, s.values[column].get());
      steps.resize(s.rows_in_file);
      strains.resize(s.rows_in_file);
    }
    for (std::size_t r = 0; r < s.buffered_steps.size(); ++r) {
      steps.push_back(s.buffered_steps[r]);
      strains.push_back(s.buffered_values[r * s.columns.size() + column]);
    }
    if (steps.empty()) return {};
    std::vector<double> out;
    for (const std::int64_t step : snapshots.steps) {
      const auto after = std::lower_bound(steps.begin(), steps.end(), step);
      if (after == steps.end()) {
        out.push_back(strains.back());
      } else if (*after == step || after == steps.begin()) {
        out.push_back(strains[static_cast<std::size_t>(after - steps.begin())]);
      } else {
        const auto k = static_cast<std::size_t>(after - steps.begin());
        const double w = static_cast<double>(step - steps[k - 1]) / static_cast<double>(steps[k] - steps[k - 1]);
        out.push_back(strains[k - 1] + w * (strains[k] - strains[k - 1]));
      }
    }
    return out;
  }

  void build_layout(const CaseOutputOptions& options) {
    file = hdf5::create_file(ctx, options.overwrite);
    {
      Handle h5md = hdf5::create_group(ctx, file.get(), "h5md");
      const std::array<std::int32_t, 2> h5md_version{1, 1};
      hdf5::write_attribute(ctx, h5md.get(), "version", h5md_version);
      // H5MD asks for fixed-length strings in its metadata.
      Handle author = hdf5::create_group(ctx, h5md.get(), "author");
      hdf5::write_attribute(ctx, author.get(), "name", options.author, hdf5::StringStorage::fixed_length);
      Handle creator = hdf5::create_group(ctx, h5md.get(), "creator");
      hdf5::write_attribute(ctx, creator.get(), "name", "triax", hdf5::StringStorage::fixed_length);
      hdf5::write_attribute(ctx, creator.get(), "version", options.creator_version, hdf5::StringStorage::fixed_length);
      Handle modules = hdf5::create_group(ctx, h5md.get(), "modules");
      Handle units = hdf5::create_group(ctx, modules.get(), "units");
      const std::array<std::int32_t, 2> units_version{1, 0};
      hdf5::write_attribute(ctx, units.get(), "version", units_version);
      hdf5::write_ascii_attribute(ctx, units.get(), "system", "SI");
    }
    parameters = hdf5::create_group(ctx, file.get(), "parameters");
    {
      Handle particles = hdf5::create_group(ctx, file.get(), "particles");
      particles_all = hdf5::create_group(ctx, particles.get(), "all");
    }
    box = hdf5::create_group(ctx, particles_all.get(), "box");
    hdf5::write_attribute(ctx, box.get(), "dimension", std::int64_t{3});
    const std::array<std::string, 3> boundary{"periodic", "periodic", "periodic"};
    hdf5::write_attribute(ctx, box.get(), "boundary", boundary, hdf5::StringStorage::fixed_length);
    observables = hdf5::create_group(ctx, file.get(), "observables");
    {
      Handle bonds = hdf5::create_group(ctx, file.get(), "bonds");
      breaks_group = hdf5::create_group(ctx, bonds.get(), "breaks");
    }
    for (std::size_t k = 0; k < break_columns.size(); ++k) {
      const BreakColumn& column = break_columns[k];
      breaks.columns[k] = hdf5::create_rows_dataset(ctx, breaks_group.get(), column.name,
                                                    column.integer ? H5T_STD_I64LE : H5T_IEEE_F64LE, {});
      write_unit(ctx, breaks.columns[k].get(), column.unit);
    }
    hdf5::flush_file(ctx, file.get());
  }

  void load_layout() {
    file = hdf5::open_file_for_writing(ctx);
    for (const char* required : {"h5md", "parameters", "observables", "particles", "bonds"})
      if (!hdf5::link_exists(ctx, file.get(), required))
        ctx.fail(fmt::format("not a triax case file: it has no /{} group", required));
    parameters = hdf5::open_group(ctx, file.get(), "parameters");
    observables = hdf5::open_group(ctx, file.get(), "observables");
    particles_all = hdf5::open_group(ctx, file.get(), "particles/all");
    box = hdf5::open_group(ctx, particles_all.get(), "box");
    breaks_group = hdf5::open_group(ctx, file.get(), "bonds/breaks");
    load_series();
    load_snapshots();
    load_breaks();
    // A file closed without snapshots holds the cell of every row as its box; the run that continues
    // it may add snapshots, whose box edges are another element: it is written again at close.
    if (snapshots.particles == 0 && hdf5::link_exists(ctx, box.get(), "edges"))
      hdf5::remove_link(ctx, box.get(), "edges");
    hdf5::flush_file(ctx, file.get());
    write_xdmf();
  }

  void load_series() {
    SeriesState& s = series_state;
    if (!hdf5::link_exists(ctx, observables.get(), stage_element)) return;
    Handle stage_group = hdf5::open_group(ctx, observables.get(), stage_element);
    s.step = hdf5::open_dataset(ctx, stage_group.get(), "step");
    s.time = hdf5::open_dataset(ctx, stage_group.get(), "time");
    s.stage = hdf5::open_dataset(ctx, stage_group.get(), "value");
    std::vector<hid_t> datasets{s.step.get(), s.time.get(), s.stage.get()};
    for (const std::string& name : hdf5::read_string_array_attribute(ctx, observables.get(), "columns")) {
      Handle group = hdf5::open_group(ctx, observables.get(), name);
      Handle value = hdf5::open_dataset(ctx, group.get(), "value");
      const std::string unit = hdf5::has_attribute(ctx, value.get(), "unit")
                                   ? hdf5::read_string_attribute(ctx, value.get(), "unit")
                                   : std::string();
      s.columns.push_back({name, unit});
      datasets.push_back(value.get());
      s.values.push_back(std::move(value));
    }
    if (hdf5::has_attribute(ctx, observables.get(), "stage_names"))
      s.stage_names = hdf5::read_string_array_attribute(ctx, observables.get(), "stage_names");
    s.rows_in_file = common_rows(ctx, datasets);
    s.last_step = last_step_of(ctx, s.step.get());
    s.declared = true;
  }

  void load_snapshots() {
    SnapshotState& s = snapshots;
    if (!hdf5::link_exists(ctx, particles_all.get(), "position")) return;
    s.step = hdf5::open_dataset(ctx, particles_all.get(), "position/step");
    s.time = hdf5::open_dataset(ctx, particles_all.get(), "position/time");
    s.position = hdf5::open_dataset(ctx, particles_all.get(), "position/value");
    s.velocity = hdf5::open_dataset(ctx, particles_all.get(), "velocity/value");
    s.radius = hdf5::open_dataset(ctx, particles_all.get(), "radius/value");
    s.id = hdf5::open_dataset(ctx, particles_all.get(), "id/value");
    if (!hdf5::link_exists(ctx, particles_all.get(), "image"))
      ctx.fail("its snapshots have no /particles/all/image (a file of an older triax): it cannot be continued");
    s.image = hdf5::open_dataset(ctx, particles_all.get(), "image/value");
    s.edges = hdf5::open_dataset(ctx, box.get(), "edges/value");
    const auto shape = hdf5::dimensions(ctx, s.position.get());
    if (shape.size() != 3 || shape[1] == 0 || shape[2] != 3)
      ctx.fail("/particles/all/position/value is not [snapshots][particles][3]");
    s.particles = shape[1];
    if (!hdf5::link_exists(ctx, file.get(), "connectivity"))
      ctx.fail("its snapshots have no /connectivity (a file of an older triax): it cannot be continued");
    const auto open_pairs = [&](PairTable& table, const std::string& name, bool forces) {
      Handle group = hdf5::open_group(ctx, file.get(), "connectivity/" + name);
      table.value = hdf5::open_dataset(ctx, group.get(), "value");
      table.image = hdf5::open_dataset(ctx, group.get(), "image");
      table.count = hdf5::open_dataset(ctx, group.get(), "count");
      if (forces) {
        table.normal_force = hdf5::open_dataset(ctx, group.get(), "normal_force");
        table.tangential_force = hdf5::open_dataset(ctx, group.get(), "tangential_force");
      }
    };
    open_pairs(s.bonds, "bonds", false);
    open_pairs(s.contacts, "contacts", true);
    std::vector<hid_t> datasets{s.step.get(),   s.time.get(), s.position.get(), s.velocity.get(),
                                s.radius.get(), s.id.get(),   s.edges.get()};
    for (const PairTable* table : {&s.bonds, &s.contacts})
      for (hid_t d : table->datasets()) datasets.push_back(d);
    const hsize_t rows = common_rows(ctx, datasets);
    for (PairTable* table : {&s.bonds, &s.contacts}) {
      table->counts = hdf5::read_int64_column(ctx, table->count.get());
      table->counts.resize(rows);
    }
    s.steps = hdf5::read_int64_column(ctx, s.step.get());
    s.times = hdf5::read_double_column(ctx, s.time.get());
    s.steps.resize(rows);
    s.times.resize(rows);
  }

  void load_breaks() {
    std::vector<hid_t> datasets;
    for (std::size_t k = 0; k < break_columns.size(); ++k) {
      breaks.columns[k] = hdf5::open_dataset(ctx, breaks_group.get(), break_columns[k].name);
      datasets.push_back(breaks.columns[k].get());
    }
    breaks.rows_in_file = common_rows(ctx, datasets);
    breaks.last_step = last_step_of(ctx, breaks.columns[0].get());
  }

  void declare_series(const std::vector<SeriesColumn>& columns) {
    SeriesState& s = series_state;
    if (s.declared) {
      const bool same = columns.size() == s.columns.size() &&
                        std::equal(columns.begin(), columns.end(), s.columns.begin(),
                                   [](const auto& a, const auto& b) { return a.name == b.name && a.unit == b.unit; });
      if (!same)
        ctx.fail(fmt::format("time-series columns are already declared as ({}); cannot redeclare them as ({})",
                             describe(s.columns), describe(columns)));
      return;
    }
    if (columns.empty()) ctx.fail("declare at least one time-series column");
    std::vector<std::string> names;
    for (const SeriesColumn& column : columns) {
      check_column_name(ctx, column.name);
      if (std::find(names.begin(), names.end(), column.name) != names.end())
        ctx.fail(fmt::format("time-series column '{}' is declared twice", column.name));
      names.push_back(column.name);
    }
    Handle stage_group = hdf5::create_group(ctx, observables.get(), stage_element);
    s.step = hdf5::create_rows_dataset(ctx, stage_group.get(), "step", H5T_STD_I64LE, {});
    s.time = hdf5::create_rows_dataset(ctx, stage_group.get(), "time", H5T_IEEE_F64LE, {});
    write_unit(ctx, s.time.get(), "s");
    s.stage = hdf5::create_rows_dataset(ctx, stage_group.get(), "value", H5T_STD_I32LE, {});
    for (const SeriesColumn& column : columns) {
      Handle group = hdf5::create_group(ctx, observables.get(), column.name);
      // H5MD: elements sampled together share step and time by hard links.
      hdf5::hard_link(ctx, s.step.get(), group.get(), "step");
      hdf5::hard_link(ctx, s.time.get(), group.get(), "time");
      Handle value = hdf5::create_rows_dataset(ctx, group.get(), "value", H5T_IEEE_F64LE, {});
      write_unit(ctx, value.get(), column.unit);
      s.values.push_back(std::move(value));
    }
    hdf5::write_attribute(ctx, observables.get(), "columns", names);
    s.columns = columns;
    s.declared = true;
    hdf5::flush_file(ctx, file.get());
  }

  void append_series_row(std::int64_t step, double time, std::string_view stage, std::span<const double> values) {
    SeriesState& s = series_state;
    if (!s.declared) ctx.fail("time-series row appended before its columns were declared");
    if (values.size() != s.columns.size())
      ctx.fail(fmt::format("time-series row at step {} has {} values for {} columns ({})", step, values.size(),
                           s.columns.size(), describe(s.columns)));
    if (step < s.last_step)
      ctx.fail(
          fmt::format("time-series step {} comes after step {}; steps must not decrease "
                      "(a resumed run calls truncate_after(checkpoint step) first)",
                      step, s.last_step));
    auto code = std::find(s.stage_names.begin(), s.stage_names.end(), stage) - s.stage_names.begin();
    if (code == static_cast<std::ptrdiff_t>(s.stage_names.size())) {
      s.stage_names.emplace_back(stage);
      s.stage_names_changed = true;
    }
    s.buffered_steps.push_back(step);
    s.buffered_times.push_back(time);
    s.buffered_stages.push_back(static_cast<std::int32_t>(code));
    s.buffered_values.insert(s.buffered_values.end(), values.begin(), values.end());
    s.last_step = step;
  }

  [[nodiscard]] bool series_buffer_full() const { return series_state.buffered_steps.size() >= rows_per_write; }

  void write_series_rows() {
    SeriesState& s = series_state;
    if (s.stage_names_changed) {
      // Before the rows, so that no stored code lacks its name.
      hdf5::write_attribute(ctx, observables.get(), "stage_names", s.stage_names);
      s.stage_names_changed = false;
    }
    const hsize_t rows = s.buffered_steps.size();
    if (rows == 0) return;
    hdf5::append_rows(ctx, s.step.get(), H5T_NATIVE_INT64, s.buffered_steps.data(), rows);
    hdf5::append_rows(ctx, s.time.get(), H5T_NATIVE_DOUBLE, s.buffered_times.data(), rows);
    hdf5::append_rows(ctx, s.stage.get(), H5T_NATIVE_INT32, s.buffered_stages.data(), rows);
    std::vector<double> column_values(rows);
    const std::size_t width = s.columns.size();
    for (std::size_t c = 0; c < width; ++c) {
      for (std::size_t r = 0; r < rows; ++r) column_values[r] = s.buffered_values[r * width + c];
      hdf5::append_rows(ctx, s.values[c].get(), H5T_NATIVE_DOUBLE, column_values.data(), rows);
    }
    s.rows_in_file += rows;
    s.buffered_steps.clear();
    s.buffered_times.clear();
    s.buffered_stages.clear();
    s.buffered_values.clear();
    hdf5::flush_file(ctx, file.get());
  }

  void create_snapshot_datasets(hsize_t particles) {
    SnapshotState& s = snapshots;
    const std::array<hsize_t, 2> vectors{particles, 3};
    const std::array<hsize_t, 1> scalars{particles};
    const std::array<hsize_t, 1> edges{3};
    Handle position = hdf5::create_group(ctx, particles_all.get(), "position");
    s.step = hdf5::create_rows_dataset(ctx, position.get(), "step", H5T_STD_I64LE, {});
    s.time = hdf5::create_rows_dataset(ctx, position.get(), "time", H5T_IEEE_F64LE, {});
    write_unit(ctx, s.time.get(), "s");
    s.position = hdf5::create_rows_dataset(ctx, position.get(), "value", H5T_IEEE_F64LE, vectors);
    write_unit(ctx, s.position.get(), "m");
    auto element = [&](hid_t parent, const char* name, hid_t type, std::span<const hsize_t> shape, const char* unit) {
      Handle group = hdf5::create_group(ctx, parent, name);
      // H5MD requires box/edges to share position's step and time; the others do as sampled together.
      hdf5::hard_link(ctx, s.step.get(), group.get(), "step");
      hdf5::hard_link(ctx, s.time.get(), group.get(), "time");
      Handle value = hdf5::create_rows_dataset(ctx, group.get(), "value", type, shape);
      write_unit(ctx, value.get(), unit);
      return value;
    };
    s.velocity = element(particles_all.get(), "velocity", H5T_IEEE_F64LE, vectors, "m s-1");
    s.radius = element(particles_all.get(), "radius", H5T_IEEE_F64LE, scalars, "m");
    s.id = element(particles_all.get(), "id", H5T_STD_I64LE, scalars, "");
    // H5MD image: the cell edges each particle crossed since the scene began (unwrapped
    // position = position + image · edges).
    s.image = element(particles_all.get(), "image", H5T_STD_I32LE, vectors, "");
    s.edges = element(box.get(), "edges", H5T_IEEE_F64LE, edges, "m");
    // H5MD connectivity (proposal 103): pairs of particle indices, sampled with the positions.
    Handle connectivity = hdf5::create_group(ctx, file.get(), "connectivity");
    const auto pair_table = [&](PairTable& table, const char* name, bool forces) {
      Handle group = hdf5::create_group(ctx, connectivity.get(), name);
      hdf5::hard_link(ctx, s.step.get(), group.get(), "step");
      hdf5::hard_link(ctx, s.time.get(), group.get(), "time");
      hdf5::write_object_reference_attribute(ctx, group.get(), "particles_group", file.get(), "/particles/all");
      const std::int64_t no_particle = -1;
      const std::int32_t no_image = 0;
      const double no_force = std::numeric_limits<double>::quiet_NaN();
      const std::array<hsize_t, 1> pair{2}, vector{3};
      table.value = hdf5::create_ragged_rows_dataset(ctx, group.get(), "value", H5T_STD_I64LE, pair, H5T_NATIVE_INT64,
                                                     &no_particle);
      table.image = hdf5::create_ragged_rows_dataset(ctx, group.get(), "image", H5T_STD_I32LE, vector, H5T_NATIVE_INT32,
                                                     &no_image);
      table.count = hdf5::create_rows_dataset(ctx, group.get(), "count", H5T_STD_I64LE, {});
      if (!forces) return;
      table.normal_force = hdf5::create_ragged_rows_dataset(ctx, group.get(), "normal_force", H5T_IEEE_F64LE, vector,
                                                            H5T_NATIVE_DOUBLE, &no_force);
      write_unit(ctx, table.normal_force.get(), "N");
      table.tangential_force = hdf5::create_ragged_rows_dataset(ctx, group.get(), "tangential_force", H5T_IEEE_F64LE,
                                                                vector, H5T_NATIVE_DOUBLE, &no_force);
      write_unit(ctx, table.tangential_force.get(), "N");
    };
    pair_table(s.bonds, "bonds", false);
    pair_table(s.contacts, "contacts", true);
    s.particles = particles;
  }

  /// One snapshot's row of a pair table.
  void append_pairs(PairTable& table, std::span<const ParticlePair> pairs, std::span<const Vec3> normal,
                    std::span<const Vec3> tangential) {
    const std::size_t m = pairs.size();
    std::vector<std::int64_t> indices(2 * m);
    std::vector<std::int32_t> images(3 * m);
    for (std::size_t k = 0; k < m; ++k) {
      indices[2 * k] = pairs[k].first;
      indices[2 * k + 1] = pairs[k].second;
      for (int a = 0; a < 3; ++a) images[3 * k + a] = pairs[k].image[a];
    }
    hdf5::append_ragged_row(ctx, table.value.get(), H5T_NATIVE_INT64, indices.data(), m);
    hdf5::append_ragged_row(ctx, table.image.get(), H5T_NATIVE_INT32, images.data(), m);
    if (table.normal_force) {
      std::vector<double> xyz(3 * m);
      for (const auto& [dataset, forces] :
           {std::pair{table.normal_force.get(), normal}, std::pair{table.tangential_force.get(), tangential}}) {
        for (std::size_t k = 0; k < m; ++k)
          for (int a = 0; a < 3; ++a) xyz[3 * k + a] = forces[k][a];
        hdf5::append_ragged_row(ctx, dataset, H5T_NATIVE_DOUBLE, xyz.data(), m);
      }
    }
    const auto count = static_cast<std::int64_t>(m);
    hdf5::append_rows(ctx, table.count.get(), H5T_NATIVE_INT64, &count, 1);
    table.counts.push_back(count);
  }

  void append_snapshot(std::int64_t step, double time, std::span<const Vec3> positions,
                       std::span<const Vec3> velocities, std::span<const double> radii, const Vec3& box_edges,
                       const ContactNetwork* network, std::span<const std::array<std::int32_t, 3>> images) {
    SnapshotState& s = snapshots;
    const std::size_t n = radii.size();
    if (!images.empty() && images.size() != n)
      ctx.fail(fmt::format("snapshot at step {}: {} images for {} particles", step, images.size(), n));
    if (n == 0) ctx.fail(fmt::format("snapshot at step {} has no particles", step));
    if (network) {
      if (network->normal_forces.size() != network->contacts.size() ||
          network->tangential_forces.size() != network->contacts.size())
        ctx.fail(fmt::format("snapshot at step {}: {} contacts with {} normal and {} tangential forces", step,
                             network->contacts.size(), network->normal_forces.size(),
                             network->tangential_forces.size()));
      for (const auto* pairs : {&network->bonds, &network->contacts})
        for (const ParticlePair& pair : *pairs)
          if (pair.first < 0 || pair.second < 0 || pair.first >= static_cast<std::int64_t>(n) ||
              pair.second >= static_cast<std::int64_t>(n))
            ctx.fail(fmt::format("snapshot at step {}: pair ({}, {}) names a particle outside 0..{}", step, pair.first,
                                 pair.second, n - 1));
    }
    if (positions.size() != n || (!velocities.empty() && velocities.size() != n))
      ctx.fail(fmt::format("snapshot at step {}: {} positions, {} velocities, {} radii; they must agree", step,
                           positions.size(), velocities.size(), n));
    if (s.particles != 0 && s.particles != n)
      ctx.fail(fmt::format("snapshot at step {} has {} particles; the file's snapshots have {}", step, n, s.particles));
    if (!s.steps.empty() && step < s.steps.back())
      ctx.fail(
          fmt::format("snapshot step {} comes after step {}; steps must not decrease "
                      "(a resumed run calls truncate_after(checkpoint step) first)",
                      step, s.steps.back()));
    if (s.particles == 0) create_snapshot_datasets(n);

    std::vector<double> xyz(3 * n);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) xyz[3 * i + k] = positions[i][k];
    hdf5::append_rows(ctx, s.position.get(), H5T_NATIVE_DOUBLE, xyz.data(), 1);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) xyz[3 * i + k] = velocities.empty() ? 0.0 : velocities[i][k];
    hdf5::append_rows(ctx, s.velocity.get(), H5T_NATIVE_DOUBLE, xyz.data(), 1);
    hdf5::append_rows(ctx, s.radius.get(), H5T_NATIVE_DOUBLE, radii.data(), 1);
    std::vector<std::int64_t> ids(n);
    for (std::size_t i = 0; i < n; ++i) ids[i] = static_cast<std::int64_t>(i);
    hdf5::append_rows(ctx, s.id.get(), H5T_NATIVE_INT64, ids.data(), 1);
    std::vector<std::int32_t> crossed(3 * n, 0);
    for (std::size_t i = 0; i < images.size(); ++i)
      for (int k = 0; k < 3; ++k) crossed[3 * i + k] = images[i][k];
    hdf5::append_rows(ctx, s.image.get(), H5T_NATIVE_INT32, crossed.data(), 1);
    const std::array<double, 3> edges{box_edges.x, box_edges.y, box_edges.z};
    hdf5::append_rows(ctx, s.edges.get(), H5T_NATIVE_DOUBLE, edges.data(), 1);
    if (network) {
      append_pairs(s.bonds, network->bonds, {}, {});
      append_pairs(s.contacts, network->contacts, network->normal_forces, network->tangential_forces);
    } else {
      append_pairs(s.bonds, {}, {}, {});
      append_pairs(s.contacts, {}, {}, {});
    }
    // step and time last: a row counts once all of its datasets hold it.
    hdf5::append_rows(ctx, s.time.get(), H5T_NATIVE_DOUBLE, &time, 1);
    hdf5::append_rows(ctx, s.step.get(), H5T_NATIVE_INT64, &step, 1);
    s.steps.push_back(step);
    s.times.push_back(time);
    hdf5::flush_file(ctx, file.get());
    write_xdmf();
  }

  void append_break(const BondBreak& bond_break) {
    if (bond_break.step < breaks.last_step)
      ctx.fail(
          fmt::format("bond break at step {} comes after step {}; steps must not decrease "
                      "(a resumed run calls truncate_after(checkpoint step) first)",
                      bond_break.step, breaks.last_step));
    breaks.buffered.push_back(bond_break);
    breaks.last_step = bond_break.step;
  }

  [[nodiscard]] bool breaks_buffer_full() const { return breaks.buffered.size() >= rows_per_write; }

  void write_break_rows() {
    const hsize_t rows = breaks.buffered.size();
    if (rows == 0) return;
    std::vector<std::int64_t> integers(rows);
    std::vector<double> reals(rows);
    for (std::size_t k = 0; k < break_columns.size(); ++k) {
      if (break_columns[k].integer) {
        for (std::size_t r = 0; r < rows; ++r) integers[r] = break_integer(breaks.buffered[r], k);
        hdf5::append_rows(ctx, breaks.columns[k].get(), H5T_NATIVE_INT64, integers.data(), rows);
      } else {
        for (std::size_t r = 0; r < rows; ++r) reals[r] = break_real(breaks.buffered[r], k);
        hdf5::append_rows(ctx, breaks.columns[k].get(), H5T_NATIVE_DOUBLE, reals.data(), rows);
      }
    }
    breaks.rows_in_file += rows;
    breaks.buffered.clear();
    hdf5::flush_file(ctx, file.get());
  }

  void write_everything() {
    if (series_state.declared) write_series_rows();
    write_break_rows();
    hdf5::flush_file(ctx, file.get());
  }

  void truncate_after(std::int64_t last_kept, std::size_t series_rows_at_last_kept) {
    write_everything();
    SeriesState& series_rows = series_state;
    if (series_rows.declared) {
      const auto steps = hdf5::read_int64_column(ctx, series_rows.step.get());
      const auto first_at = std::lower_bound(steps.begin(), steps.end(), last_kept);
      const auto end = std::upper_bound(steps.begin(), steps.end(), last_kept);
      const auto kept_at = std::min<std::size_t>(static_cast<std::size_t>(end - first_at), series_rows_at_last_kept);
      const auto rows = static_cast<hsize_t>(first_at - steps.begin()) + kept_at;
      series_rows.last_step = rows == 0 ? no_step : steps[rows - 1];
      // step and time are one object each, however many columns link them.
      hdf5::resize_rows(ctx, series_rows.step.get(), rows);
      hdf5::resize_rows(ctx, series_rows.time.get(), rows);
      hdf5::resize_rows(ctx, series_rows.stage.get(), rows);
      for (const Handle& value : series_rows.values) hdf5::resize_rows(ctx, value.get(), rows);
      series_rows.rows_in_file = rows;
    }
    SnapshotState& s = snapshots;
    if (s.particles != 0) {
      std::int64_t last_snapshot_step = no_step;
      const hsize_t rows = rows_through(ctx, s.step.get(), last_kept, last_snapshot_step);
      for (const Handle* dataset : {&s.step, &s.time, &s.position, &s.velocity, &s.radius, &s.id, &s.image, &s.edges})
        hdf5::resize_rows(ctx, dataset->get(), rows);
      for (PairTable* table : {&s.bonds, &s.contacts}) {
        for (hid_t dataset : table->datasets()) hdf5::resize_rows(ctx, dataset, rows);
        table->counts.resize(rows);
      }
      s.steps.resize(rows);
      s.times.resize(rows);
    }
    const hsize_t break_rows = rows_through(ctx, breaks.columns[0].get(), last_kept, breaks.last_step);
    for (const Handle& column : breaks.columns) hdf5::resize_rows(ctx, column.get(), break_rows);
    breaks.rows_in_file = break_rows;
    hdf5::flush_file(ctx, file.get());
    write_xdmf();
  }

  /// A file without snapshots still has a box (H5MD): /particles/all/box/edges as the cell of each
  /// row of the time series (the columns cell_x, cell_y, cell_z), its step and time hard links to the
  /// series'. Without those columns or rows, none.
  void write_box_of_rows() {
    const SeriesState& s = series_state;
    if (snapshots.particles != 0 || !s.declared || s.rows_in_file == 0) return;
    std::array<std::size_t, 3> column{};
    for (std::size_t k = 0; k < 3; ++k) {
      const std::string name = std::string("cell_") + "xyz"[k];
      const auto found =
          std::find_if(s.columns.begin(), s.columns.end(), [&](const SeriesColumn& c) { return c.name == name; });
      if (found == s.columns.end()) return;
      column[k] = static_cast<std::size_t>(found - s.columns.begin());
    }
    if (hdf5::link_exists(ctx, box.get(), "edges")) hdf5::remove_link(ctx, box.get(), "edges");
    Handle group = hdf5::create_group(ctx, box.get(), "edges");
    hdf5::hard_link(ctx, s.step.get(), group.get(), "step");
    hdf5::hard_link(ctx, s.time.get(), group.get(), "time");
    const std::array<hsize_t, 1> edge_shape{3};
    Handle value = hdf5::create_rows_dataset(ctx, group.get(), "value", H5T_IEEE_F64LE, edge_shape);
    write_unit(ctx, value.get(), "m");
    std::array<std::vector<double>, 3> edges;
    for (std::size_t k = 0; k < 3; ++k) {
      edges[k] = hdf5::read_double_column(ctx, s.values[column[k]].get());
      edges[k].resize(s.rows_in_file);
    }
    std::vector<double> rows(3 * s.rows_in_file);
    for (std::size_t r = 0; r < s.rows_in_file; ++r)
      for (std::size_t k = 0; k < 3; ++k) rows[3 * r + k] = edges[k][r];
    hdf5::append_rows(ctx, value.get(), H5T_NATIVE_DOUBLE, rows.data(), s.rows_in_file);
    hdf5::flush_file(ctx, file.get());
  }

  /// The side files mirror the stored snapshots; with none, there are none.
  void write_xdmf() {
    if (snapshots.steps.empty()) {
      remove_xdmf_files();
      return;
    }
    XdmfParticleSeries description{.hdf5_file = path.filename().string(),
                                   .position_dataset = position_value_path,
                                   .velocity_dataset = velocity_value_path,
                                   .radius_dataset = radius_value_path,
                                   .id_dataset = id_value_path,
                                   .particles = snapshots.particles,
                                   .steps = snapshots.steps,
                                   .times = snapshots.times,
                                   .time_values = {}};
    write_particle_series_xdmf(description, xdmf_path());
    // The shear's files: time = axial strain (known once the series has it at every snapshot).
    description.time_values = snapshot_axial_strains();
    if (description.time_values.size() != snapshots.steps.size()) {
      remove_xdmf_files(1);
      return;
    }
    write_particle_series_xdmf(description, strain_xdmf_path());
    std::vector<double> edges = hdf5::read_double_values(ctx, snapshots.edges.get());
    edges.resize(3 * snapshots.steps.size());
    write_xdmf_file(cell_series_xdmf(description, edges), side_path("-cell.xdmf"));
    const auto pairs_file = [&](const PairTable& table, const char* name,
                                std::vector<std::pair<std::string, std::string>> vectors) {
      const std::filesystem::path file = side_path(fmt::format("-{}.xdmf", name));
      if (std::none_of(table.counts.begin(), table.counts.end(), [](std::int64_t c) { return c > 0; })) {
        std::error_code ignored;
        std::filesystem::remove(file, ignored);  // none at any snapshot (an uncemented case's bonds)
        return;
      }
      const std::string group = fmt::format("/connectivity/{}/", name);
      const XdmfPairSeries pairs{.dataset = group + "value",
                                 .image_dataset = group + "image",
                                 .width = hdf5::dimensions(ctx, table.value.get())[1],
                                 .counts = table.counts,
                                 .vectors = std::move(vectors)};
      write_xdmf_file(pair_series_xdmf(description, name, pairs), file);
    };
    pairs_file(snapshots.bonds, "bonds", {});
    pairs_file(snapshots.contacts, "contacts",
               {{"normal_force", "/connectivity/contacts/normal_force"},
                {"tangential_force", "/connectivity/contacts/tangential_force"}});
  }
};

}  // namespace detail

// --- TimeSeries -------------------------------------------------------------------------------

void TimeSeries::declare(const std::vector<SeriesColumn>& columns) {
  hdf5::Lock lock;
  file_->declare_series(columns);
}

bool TimeSeries::declared() const { return file_->series_state.declared; }

const std::vector<SeriesColumn>& TimeSeries::columns() const { return file_->series_state.columns; }

void TimeSeries::append(std::int64_t step, double time, std::string_view stage, std::span<const double> values) {
  hdf5::Lock lock;  // uncontended, and the error path reads HDF5's error stack
  file_->append_series_row(step, time, stage, values);
  if (file_->series_buffer_full()) file_->write_series_rows();
}

std::size_t TimeSeries::rows() const {
  return file_->series_state.rows_in_file + file_->series_state.buffered_steps.size();
}

const std::vector<std::string>& TimeSeries::stage_names() const { return file_->series_state.stage_names; }

void TimeSeries::flush() {
  hdf5::Lock lock;
  if (file_->series_state.declared) file_->write_series_rows();
}

// --- CaseOutput -------------------------------------------------------------------------------

CaseOutput::CaseOutput(std::unique_ptr<detail::CaseFile> file) : file_(std::move(file)) {}
CaseOutput::CaseOutput(CaseOutput&& other) noexcept = default;

CaseOutput& CaseOutput::operator=(CaseOutput&& other) noexcept {
  if (this != &other) {
    CaseOutput closing(std::move(*this));
    file_ = std::move(other.file_);
  }
  return *this;
}

CaseOutput::~CaseOutput() {
  if (!file_) return;
  try {
    close();
  } catch (const std::exception& error) {
    std::fprintf(stderr, "triax: closing case output: %s\n", error.what());
  }
}

CaseOutput CaseOutput::create(const std::filesystem::path& path, const CaseOutputOptions& options) {
  auto file = std::make_unique<detail::CaseFile>(path, options.rows_per_write);
  hdf5::Lock lock;
  try {
    file->build_layout(options);
    file->remove_xdmf_files();  // a stale side file would show old snapshots
  } catch (...) {
    const bool created = static_cast<bool>(file->file);
    file.reset();
    if (created) {
      std::error_code ignored;
      std::filesystem::remove(path, ignored);  // leave nothing half-written behind
    }
    throw;
  }
  return CaseOutput(std::move(file));
}

CaseOutput CaseOutput::open_for_append(const std::filesystem::path& path, std::size_t rows_per_write) {
  auto file = std::make_unique<detail::CaseFile>(path, rows_per_write);
  hdf5::Lock lock;
  try {
    file->load_layout();
  } catch (...) {
    file.reset();  // handles close under the lock
    throw;
  }
  return CaseOutput(std::move(file));
}

detail::CaseFile& CaseOutput::file() const {
  if (!file_) throw CaseOutputError("case output: used after close() or after being moved from");
  return *file_;
}

void CaseOutput::set_parameter(std::string_view name, std::string_view value) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  hdf5::write_attribute(f.ctx, f.parameters.get(), std::string(name), value);
}

void CaseOutput::set_parameter(std::string_view name, double value) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  hdf5::write_attribute(f.ctx, f.parameters.get(), std::string(name), value);
}

void CaseOutput::set_parameter(std::string_view name, std::int64_t value) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  hdf5::write_attribute(f.ctx, f.parameters.get(), std::string(name), value);
}

void CaseOutput::set_parameter(std::string_view name, std::span<const double> values) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  hdf5::write_attribute(f.ctx, f.parameters.get(), std::string(name), values);
}

void CaseOutput::set_parameter(std::string_view name, std::span<const std::int64_t> values) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  hdf5::write_attribute(f.ctx, f.parameters.get(), std::string(name), values);
}

void CaseOutput::set_parameter_unit(std::string_view name, std::string_view unit) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  hdf5::Handle units = hdf5::link_exists(f.ctx, f.parameters.get(), "units")
                           ? hdf5::open_group(f.ctx, f.parameters.get(), "units")
                           : hdf5::create_group(f.ctx, f.parameters.get(), "units");
  hdf5::write_ascii_attribute(f.ctx, units.get(), std::string(name), unit);
}

std::string CaseOutput::parameter_unit(std::string_view name) const {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  if (!hdf5::link_exists(f.ctx, f.parameters.get(), "units")) return {};
  hdf5::Handle units = hdf5::open_group(f.ctx, f.parameters.get(), "units");
  const std::string key(name);
  return hdf5::has_attribute(f.ctx, units.get(), key) ? hdf5::read_string_attribute(f.ctx, units.get(), key)
                                                      : std::string();
}

std::vector<double> CaseOutput::parameter_numbers(std::string_view name) const {
  detail::CaseFile& f = file();
  const std::string key(name);
  hdf5::Lock lock;
  if (!hdf5::has_attribute(f.ctx, f.parameters.get(), key)) return {};
  const H5T_class_t type = hdf5::attribute_class(f.ctx, f.parameters.get(), key);
  if (type != H5T_INTEGER && type != H5T_FLOAT) f.ctx.fail(fmt::format("parameter '{}' is not numeric", key));
  return hdf5::read_double_array_attribute(f.ctx, f.parameters.get(), key);
}

std::optional<ParameterValue> CaseOutput::parameter(std::string_view name) const {
  detail::CaseFile& f = file();
  const std::string key(name);
  hdf5::Lock lock;
  if (!hdf5::has_attribute(f.ctx, f.parameters.get(), key)) return std::nullopt;
  switch (hdf5::attribute_class(f.ctx, f.parameters.get(), key)) {
    case H5T_STRING:
      return hdf5::read_string_attribute(f.ctx, f.parameters.get(), key);
    case H5T_INTEGER:
      return hdf5::read_int64_attribute(f.ctx, f.parameters.get(), key);
    case H5T_FLOAT:
      return hdf5::read_double_attribute(f.ctx, f.parameters.get(), key);
    default:
      f.ctx.fail(fmt::format("parameter '{}' is neither a string, an integer nor a float", key));
  }
}

std::vector<std::string> CaseOutput::parameter_names() const {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  return hdf5::attribute_names(f.ctx, f.parameters.get());
}

TimeSeries& CaseOutput::series() { return file().series; }

void CaseOutput::append_snapshot(std::int64_t step, double time, std::span<const Vec3> positions,
                                 std::span<const Vec3> velocities, std::span<const double> radii, const Vec3& box_edges,
                                 const ContactNetwork* network, std::span<const std::array<std::int32_t, 3>> images) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  f.append_snapshot(step, time, positions, velocities, radii, box_edges, network, images);
}

void CaseOutput::append_snapshot(std::int64_t step, double time, const Packing& packing,
                                 const ContactNetwork* network) {
  append_snapshot(step, time, packing.positions, packing.velocities, packing.radii, packing.cell_edges, network,
                  packing.images);
}

std::size_t CaseOutput::snapshots() const { return file().snapshots.steps.size(); }

void CaseOutput::append_break(const BondBreak& bond_break) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  f.append_break(bond_break);
  if (f.breaks_buffer_full()) f.write_break_rows();
}

std::size_t CaseOutput::breaks() const {
  const detail::CaseFile& f = file();
  return f.breaks.rows_in_file + f.breaks.buffered.size();
}

void CaseOutput::truncate_after(std::int64_t step, std::size_t series_rows_at_step) {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  f.truncate_after(step, series_rows_at_step);
}

void CaseOutput::flush() {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  f.write_everything();
}

void CaseOutput::close() {
  detail::CaseFile& f = file();
  hdf5::Lock lock;
  try {
    f.write_everything();
    // The last snapshots' axial strains may need the rows recorded after them.
    if (!f.snapshots.steps.empty()) f.write_xdmf();
    f.write_box_of_rows();
  } catch (...) {
    file_.reset();
    throw;
  }
  file_.reset();
}

const std::filesystem::path& CaseOutput::path() const { return file().path; }

std::filesystem::path CaseOutput::xdmf_path() const { return file().xdmf_path(); }

std::string canonical_parameter_unit(std::string_view key) {
  static const std::map<std::string, std::string, std::less<>> units = {
      {"material.young_modulus", "Pa"}, {"material.density", "kg m-3"}, {"psd_diameter", "m"},
      {"first_pressure", "Pa"},         {"bonding_pressure", "Pa"},     {"confining_pressure", "Pa"},
      {"bond_strength", "J m-2"},       {"damping_frequency", "s-1"},   {"shear_strain_rate", "s-1"}};
  const auto found = units.find(key);
  return found == units.end() ? std::string() : found->second;
}

void write_canonical_parameters(CaseOutput& output, std::string_view text) {
  std::vector<double> diameters;
  std::vector<std::int64_t> counts;
  for (const auto& [key, value] : canonical_entries(text)) {
    if (key == "psd") {  // psd=diameter:count, one line per class
      const std::size_t colon = value.find(':');
      diameters.push_back(std::strtod(value.substr(0, colon).c_str(), nullptr));
      counts.push_back(colon == std::string::npos ? 0 : std::strtoll(value.c_str() + colon + 1, nullptr, 10));
      continue;
    }
    // Counts are integers; every physical quantity is a float64 even when it prints as one (300000).
    const bool count = key == "seed" || key == "particle_count" || key == "peak_rows" ||
                       (key.size() > 6 && key.compare(key.size() - 6, 6, "_steps") == 0);
    char* end = nullptr;
    const long long integer = std::strtoll(value.c_str(), &end, 10);
    if (count && !value.empty() && end == value.c_str() + value.size()) {
      output.set_parameter(key, static_cast<std::int64_t>(integer));
    } else {
      const double number = std::strtod(value.c_str(), &end);
      if (!value.empty() && end == value.c_str() + value.size())
        output.set_parameter(key, number);
      else
        output.set_parameter(key, std::string_view(value));
    }
    if (const std::string unit = canonical_parameter_unit(key); !unit.empty()) output.set_parameter_unit(key, unit);
  }
  if (!diameters.empty()) {
    output.set_parameter("psd_diameter", std::span<const double>(diameters));
    output.set_parameter("psd_count", std::span<const std::int64_t>(counts));
    output.set_parameter_unit("psd_diameter", "m");
  }
}

}  // namespace triax
