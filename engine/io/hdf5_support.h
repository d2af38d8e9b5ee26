#pragma once
// Thin RAII and error helpers over the HDF5 C API, for the engine's output files.
//
// Debian's serial HDF5 is built without its thread-safety option: two threads inside the library at
// once corrupt its global state. Every call into HDF5, in every module of the process, must hold
// hdf5::Lock (one process-wide mutex). The helpers below assume the caller holds it.
#include <hdf5.h>

#include <cstdint>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "engine/io/output_file_error.h"

namespace triax::hdf5 {

/// The one mutex that serialises HDF5 calls in this process.
std::mutex& library_mutex();

/// Holds library_mutex() for its lifetime; meanwhile HDF5 does not print its error stacks to
/// stderr (a failure becomes an OutputFileError carrying the reason instead).
class Lock {
 public:
  Lock();
  ~Lock();
  Lock(const Lock&) = delete;
  Lock& operator=(const Lock&) = delete;

 private:
  std::unique_lock<std::mutex> lock_;
  H5E_auto2_t saved_printer_ = nullptr;
  void* saved_printer_data_ = nullptr;
};

/// An HDF5 identifier, closed when the handle dies (which must happen under a Lock).
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  static constexpr hid_t invalid = -1;

  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, invalid)), closer_(other.closer_) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, invalid);
      closer_ = other.closer_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }

  void reset() {
    if (id_ >= 0 && closer_ != nullptr) closer_(id_);
    id_ = invalid;
  }
  [[nodiscard]] hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }

 private:
  hid_t id_ = invalid;
  Closer closer_ = nullptr;
};

/// The file a sequence of HDF5 calls works on, so that every failure names it.
class Context {
 public:
  explicit Context(std::string file) : file_(std::move(file)) {}
  [[nodiscard]] const std::string& file() const { return file_; }

  /// Throws OutputFileError "<file>: <what> (<HDF5's innermost reason, if any>)".
  [[noreturn]] void fail(std::string_view what) const;
  Handle check(hid_t id, Handle::Closer closer, std::string_view what) const {
    if (id < 0) fail(what);
    return {id, closer};
  }
  void check(herr_t status, std::string_view what) const {
    if (status < 0) fail(what);
  }
  bool check_bool(htri_t answer, std::string_view what) const {
    if (answer < 0) fail(what);
    return answer > 0;
  }

 private:
  std::string file_;
};

// --- files, groups, links ---------------------------------------------------------------------
/// Creates the file; refuses to replace an existing one unless `overwrite`.
Handle create_file(const Context& ctx, bool overwrite);
Handle open_file_for_writing(const Context& ctx);
/// Pushes everything HDF5 buffers to the operating system, so a killed process leaves it readable.
void flush_file(const Context& ctx, hid_t file);
/// For an open file whose buffers cannot reach the disk any more (ENOSPC, EIO, a removed device):
/// true after pointing its descriptor at an anonymous in-memory file, so that closing it (which
/// writes what HDF5 still buffers) succeeds and releases it. Without this, the failed close leaves
/// the file in HDF5's tables and the library's exit handler crashes on it. The file on disk keeps
/// what its last successful flush wrote. False, changing nothing, when the file still flushes.
bool divert_if_unwritable(hid_t file);

bool link_exists(const Context& ctx, hid_t parent, const std::string& name);
Handle create_group(const Context& ctx, hid_t parent, const std::string& name);
Handle open_group(const Context& ctx, hid_t parent, const std::string& name);
Handle open_dataset(const Context& ctx, hid_t parent, const std::string& name);
/// A second name `name` in `parent` for an open object (an HDF5 hard link: one object, two paths).
void hard_link(const Context& ctx, hid_t object, hid_t parent, const std::string& name);
/// Removes the name `name` from `parent` (the object goes when its last name does).
void remove_link(const Context& ctx, hid_t parent, const std::string& name);

// --- attributes (an existing attribute of the same name is replaced) --------------------------
enum class StringStorage { fixed_length, variable_length };

bool has_attribute(const Context& ctx, hid_t object, const std::string& name);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::int64_t value);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, double value);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const std::int32_t> values);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const std::int64_t> values);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const double> values);
/// A fixed-length ASCII string attribute, as H5MD 1.1 has its `unit` attributes.
void write_ascii_attribute(const Context& ctx, hid_t object, const std::string& name, std::string_view value);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::string_view value,
                     StringStorage storage = StringStorage::variable_length);
void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const std::string> values,
                     StringStorage storage = StringStorage::variable_length);

H5T_class_t attribute_class(const Context& ctx, hid_t object, const std::string& name);
std::int64_t read_int64_attribute(const Context& ctx, hid_t object, const std::string& name);
double read_double_attribute(const Context& ctx, hid_t object, const std::string& name);
/// Every element of a numeric attribute (scalar or array), converted to double.
std::vector<double> read_double_array_attribute(const Context& ctx, hid_t object, const std::string& name);
/// Reads fixed- and variable-length strings alike.
std::string read_string_attribute(const Context& ctx, hid_t object, const std::string& name);
std::vector<std::string> read_string_array_attribute(const Context& ctx, hid_t object, const std::string& name);
std::vector<std::string> attribute_names(const Context& ctx, hid_t object);

// --- extendible datasets: rows along the first dimension --------------------------------------
/// A chunked dataset of shape [0][item_dims...], unlimited along the first dimension.
Handle create_rows_dataset(const Context& ctx, hid_t parent, const std::string& name, hid_t file_type,
                           std::span<const hsize_t> item_dims);
/// A chunked dataset of shape [0][0][item_dims...], unlimited along its first two dimensions: a
/// row holds a variable number of items, the rest of the row padded with `fill` (of `fill_type`).
Handle create_ragged_rows_dataset(const Context& ctx, hid_t parent, const std::string& name, hid_t file_type,
                                  std::span<const hsize_t> item_dims, hid_t fill_type, const void* fill);
/// Appends one row of `items` items (C order) to a ragged dataset, widening it when they do not fit.
void append_ragged_row(const Context& ctx, hid_t dataset, hid_t memory_type, const void* data, hsize_t items);
/// A scalar attribute holding an HDF5 object reference to `target` (a path in `file`), as H5MD
/// has its particles_group attributes.
void write_object_reference_attribute(const Context& ctx, hid_t object, const std::string& name, hid_t file,
                                      const std::string& target);
std::vector<hsize_t> dimensions(const Context& ctx, hid_t dataset);
hsize_t row_count(const Context& ctx, hid_t dataset);
/// Appends `rows` rows (C order, each of the dataset's item shape) read from `data`.
void append_rows(const Context& ctx, hid_t dataset, hid_t memory_type, const void* data, hsize_t rows);
void resize_rows(const Context& ctx, hid_t dataset, hsize_t rows);
std::vector<std::int64_t> read_int64_column(const Context& ctx, hid_t dataset);
std::vector<double> read_double_column(const Context& ctx, hid_t dataset);
/// Every element of a float dataset of any shape, in C order.
std::vector<double> read_double_values(const Context& ctx, hid_t dataset);

}  // namespace triax::hdf5
