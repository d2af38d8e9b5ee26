#include "engine/io/hdf5_support.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <numeric>

#include <fmt/format.h>

namespace triax::hdf5 {
namespace {

herr_t keep_innermost_error(unsigned depth, const H5E_error2_t* error, void* reason_out) {
  if (depth > 0) return 0;
  auto& reason = *static_cast<std::string*>(reason_out);
  char minor[160] = "";
  H5Eget_msg(error->min_num, nullptr, minor, sizeof minor);
  std::string description = error->desc != nullptr ? error->desc : "";
  // The file drivers describe a failed system call at length (time, descriptor, buffer, offsets);
  // its error message is what a person needs.
  constexpr std::string_view system_message = "error message = '";
  if (const std::size_t at = description.find(system_message); at != std::string::npos) {
    const std::size_t begin = at + system_message.size();
    const std::size_t end = description.find('\'', begin);
    const std::size_t errno_at = description.find("errno = ");
    const std::string number = errno_at == std::string::npos
                                   ? ""
                                   : description.substr(errno_at + 8, description.find(',', errno_at) - errno_at - 8);
    description = fmt::format("{}{}", description.substr(begin, end == std::string::npos ? end : end - begin),
                              number.empty() ? "" : fmt::format(" (errno {})", number));
  }
  reason = fmt::format("{}: {}{}{}", error->func_name, description, minor[0] != '\0' ? "; " : "", minor);
  return 0;
}

Handle simple_space(const Context& ctx, std::span<const hsize_t> dims, std::span<const hsize_t> max_dims = {}) {
  return ctx.check(
      H5Screate_simple(static_cast<int>(dims.size()), dims.data(), max_dims.empty() ? nullptr : max_dims.data()),
      H5Sclose, "cannot create a dataspace");
}

Handle scalar_space(const Context& ctx) {
  return ctx.check(H5Screate(H5S_SCALAR), H5Sclose, "cannot create a dataspace");
}

Handle string_type(const Context& ctx, StringStorage storage, std::size_t fixed_size) {
  Handle type = ctx.check(H5Tcopy(H5T_C_S1), H5Tclose, "cannot copy the string type");
  ctx.check(H5Tset_size(type.get(), storage == StringStorage::variable_length ? H5T_VARIABLE
                                                                              : std::max<std::size_t>(fixed_size, 1)),
            "cannot size the string type");
  ctx.check(H5Tset_strpad(type.get(), H5T_STR_NULLTERM), "cannot set the string padding");
  // H5MD's unit strings are ASCII; UTF-8 is a superset that h5py decodes to str either way.
  ctx.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "cannot set the string character set");
  return type;
}

void remove_attribute_if_present(const Context& ctx, hid_t object, const std::string& name) {
  if (has_attribute(ctx, object, name))
    ctx.check(H5Adelete(object, name.c_str()), fmt::format("cannot replace attribute '{}'", name));
}

void write_raw_attribute(const Context& ctx, hid_t object, const std::string& name, hid_t file_type, hid_t space,
                         hid_t memory_type, const void* data) {
  remove_attribute_if_present(ctx, object, name);
  Handle attribute = ctx.check(H5Acreate2(object, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                               fmt::format("cannot create attribute '{}'", name));
  ctx.check(H5Awrite(attribute.get(), memory_type, data), fmt::format("cannot write attribute '{}'", name));
}

Handle open_attribute(const Context& ctx, hid_t object, const std::string& name) {
  return ctx.check(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose,
                   fmt::format("cannot open attribute '{}'", name));
}

hssize_t attribute_element_count(const Context& ctx, hid_t attribute, const std::string& name) {
  Handle space =
      ctx.check(H5Aget_space(attribute), H5Sclose, fmt::format("cannot get the dataspace of attribute '{}'", name));
  const hssize_t count = H5Sget_simple_extent_npoints(space.get());
  if (count < 0) ctx.fail(fmt::format("cannot count the elements of attribute '{}'", name));
  return count;
}

std::vector<std::string> read_strings(const Context& ctx, hid_t attribute, const std::string& name) {
  const auto count = static_cast<std::size_t>(attribute_element_count(ctx, attribute, name));
  Handle file_type =
      ctx.check(H5Aget_type(attribute), H5Tclose, fmt::format("cannot get the type of attribute '{}'", name));
  if (H5Tget_class(file_type.get()) != H5T_STRING) ctx.fail(fmt::format("attribute '{}' is not a string", name));
  std::vector<std::string> out;
  out.reserve(count);
  if (ctx.check_bool(H5Tis_variable_str(file_type.get()), "cannot inspect a string type")) {
    Handle memory_type = string_type(ctx, StringStorage::variable_length, 0);
    std::vector<char*> pointers(count, nullptr);
    ctx.check(H5Aread(attribute, memory_type.get(), pointers.data()), fmt::format("cannot read attribute '{}'", name));
    for (char* text : pointers) out.emplace_back(text != nullptr ? text : "");
    const hsize_t dims[1] = {count};
    Handle space = simple_space(ctx, dims);
    H5Dvlen_reclaim(memory_type.get(), space.get(), H5P_DEFAULT, pointers.data());
  } else {
    const std::size_t size = H5Tget_size(file_type.get());
    Handle memory_type = ctx.check(H5Tcopy(file_type.get()), H5Tclose, "cannot copy a string type");
    std::vector<char> buffer(count * size + 1, '\0');
    ctx.check(H5Aread(attribute, memory_type.get(), buffer.data()), fmt::format("cannot read attribute '{}'", name));
    for (std::size_t k = 0; k < count; ++k) {
      const char* begin = buffer.data() + k * size;
      out.emplace_back(begin, std::find(begin, begin + size, '\0'));
    }
  }
  return out;
}

}  // namespace

std::mutex& library_mutex() {
  static std::mutex mutex;
  return mutex;
}

Lock::Lock() : lock_(library_mutex()) {
  // HDF5's exit handler would close files left open after a failure, where a second failure
  // crashes it; every file is closed explicitly instead (divert_if_unwritable).
  static const bool no_exit_handler = [] { return H5dont_atexit() >= 0; }();
  (void)no_exit_handler;
  H5Eget_auto2(H5E_DEFAULT, &saved_printer_, &saved_printer_data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  H5Eclear2(H5E_DEFAULT);
}

Lock::~Lock() { H5Eset_auto2(H5E_DEFAULT, saved_printer_, saved_printer_data_); }

void Context::fail(std::string_view what) const {
  std::string reason;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, keep_innermost_error, &reason);
  H5Eclear2(H5E_DEFAULT);
  if (reason.empty()) throw OutputFileError(fmt::format("{}: {}", file_, what));
  throw OutputFileError(fmt::format("{}: {} (HDF5 {})", file_, what, reason));
}

Handle create_file(const Context& ctx, bool overwrite) {
  Handle access = ctx.check(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot create file access properties");
  // File format of HDF5 1.8 (H5MD's recommendation): object times tracked, and no "open for
  // writing" superblock flag, so a file left by a killed process opens again without h5clear.
  ctx.check(H5Pset_libver_bounds(access.get(), H5F_LIBVER_V18, H5F_LIBVER_V18), "cannot set the file format version");
  ctx.check(H5Pset_fclose_degree(access.get(), H5F_CLOSE_STRONG), "cannot set the file close degree");
  if (!overwrite && std::filesystem::exists(ctx.file()))
    ctx.fail("the file exists already (open it for appending, or allow overwriting)");
  const unsigned mode = overwrite ? H5F_ACC_TRUNC : H5F_ACC_EXCL;
  return ctx.check(H5Fcreate(ctx.file().c_str(), mode, H5P_DEFAULT, access.get()), H5Fclose, "cannot create the file");
}

Handle open_file_for_writing(const Context& ctx) {
  if (!std::filesystem::exists(ctx.file())) ctx.fail("no such file");
  Handle access = ctx.check(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot create file access properties");
  ctx.check(H5Pset_libver_bounds(access.get(), H5F_LIBVER_V18, H5F_LIBVER_V18), "cannot set the file format version");
  ctx.check(H5Pset_fclose_degree(access.get(), H5F_CLOSE_STRONG), "cannot set the file close degree");
  return ctx.check(H5Fopen(ctx.file().c_str(), H5F_ACC_RDWR, access.get()), H5Fclose,
                   "cannot open the file for writing");
}

void flush_file(const Context& ctx, hid_t file) {
  ctx.check(H5Fflush(file, H5F_SCOPE_GLOBAL), "cannot flush the file");
}

bool divert_if_unwritable(hid_t file) {
  if (H5Fflush(file, H5F_SCOPE_GLOBAL) >= 0) return false;
  H5Eclear2(H5E_DEFAULT);
  void* handle = nullptr;
  if (H5Fget_vfd_handle(file, H5P_DEFAULT, &handle) < 0 || handle == nullptr) return false;
  const int descriptor = *static_cast<int*>(handle);
  const int discard = ::memfd_create("triax-unwritable-hdf5", MFD_CLOEXEC);
  if (discard < 0) return false;
  const bool diverted = ::dup2(discard, descriptor) >= 0;
  ::close(discard);
  return diverted;
}

bool link_exists(const Context& ctx, hid_t parent, const std::string& name) {
  return ctx.check_bool(H5Lexists(parent, name.c_str(), H5P_DEFAULT), fmt::format("cannot look up '{}'", name));
}

Handle create_group(const Context& ctx, hid_t parent, const std::string& name) {
  return ctx.check(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                   fmt::format("cannot create group '{}'", name));
}

Handle open_group(const Context& ctx, hid_t parent, const std::string& name) {
  return ctx.check(H5Gopen2(parent, name.c_str(), H5P_DEFAULT), H5Gclose, fmt::format("cannot open group '{}'", name));
}

Handle open_dataset(const Context& ctx, hid_t parent, const std::string& name) {
  return ctx.check(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose,
                   fmt::format("cannot open dataset '{}'", name));
}

void hard_link(const Context& ctx, hid_t object, hid_t parent, const std::string& name) {
  ctx.check(H5Olink(object, parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT), fmt::format("cannot link '{}'", name));
}

void remove_link(const Context& ctx, hid_t parent, const std::string& name) {
  ctx.check(H5Ldelete(parent, name.c_str(), H5P_DEFAULT), fmt::format("cannot remove '{}'", name));
}

bool has_attribute(const Context& ctx, hid_t object, const std::string& name) {
  return ctx.check_bool(H5Aexists(object, name.c_str()), fmt::format("cannot look up attribute '{}'", name));
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::int64_t value) {
  Handle space = scalar_space(ctx);
  write_raw_attribute(ctx, object, name, H5T_STD_I64LE, space.get(), H5T_NATIVE_INT64, &value);
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, double value) {
  Handle space = scalar_space(ctx);
  write_raw_attribute(ctx, object, name, H5T_IEEE_F64LE, space.get(), H5T_NATIVE_DOUBLE, &value);
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const std::int32_t> values) {
  const hsize_t dims[1] = {values.size()};
  Handle space = simple_space(ctx, dims);
  write_raw_attribute(ctx, object, name, H5T_STD_I32LE, space.get(), H5T_NATIVE_INT32, values.data());
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const std::int64_t> values) {
  const hsize_t dims[1] = {values.size()};
  Handle space = simple_space(ctx, dims);
  write_raw_attribute(ctx, object, name, H5T_STD_I64LE, space.get(), H5T_NATIVE_INT64, values.data());
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const double> values) {
  const hsize_t dims[1] = {values.size()};
  Handle space = simple_space(ctx, dims);
  write_raw_attribute(ctx, object, name, H5T_IEEE_F64LE, space.get(), H5T_NATIVE_DOUBLE, values.data());
}

void write_ascii_attribute(const Context& ctx, hid_t object, const std::string& name, std::string_view value) {
  const std::string text(value);
  Handle type = ctx.check(H5Tcopy(H5T_C_S1), H5Tclose, "cannot copy the string type");
  ctx.check(H5Tset_size(type.get(), std::max<std::size_t>(text.size(), 1)), "cannot size the string type");
  ctx.check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "cannot set the string padding");
  ctx.check(H5Tset_cset(type.get(), H5T_CSET_ASCII), "cannot set the string character set");
  Handle space = scalar_space(ctx);
  std::string buffer = text.empty() ? std::string(1, '\0') : text;
  write_raw_attribute(ctx, object, name, type.get(), space.get(), type.get(), buffer.data());
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::string_view value,
                     StringStorage storage) {
  const std::string text(value);
  Handle type = string_type(ctx, storage, text.size() + 1);
  Handle space = scalar_space(ctx);
  if (storage == StringStorage::variable_length) {
    const char* pointer = text.c_str();
    write_raw_attribute(ctx, object, name, type.get(), space.get(), type.get(), &pointer);
  } else {
    write_raw_attribute(ctx, object, name, type.get(), space.get(), type.get(), text.c_str());
  }
}

void write_attribute(const Context& ctx, hid_t object, const std::string& name, std::span<const std::string> values,
                     StringStorage storage) {
  const hsize_t dims[1] = {values.size()};
  Handle space = simple_space(ctx, dims);
  if (storage == StringStorage::variable_length) {
    Handle type = string_type(ctx, storage, 0);
    std::vector<const char*> pointers;
    for (const std::string& value : values) pointers.push_back(value.c_str());
    write_raw_attribute(ctx, object, name, type.get(), space.get(), type.get(), pointers.data());
  } else {
    std::size_t size = 1;
    for (const std::string& value : values) size = std::max(size, value.size() + 1);
    Handle type = string_type(ctx, storage, size);
    std::vector<char> buffer(values.size() * size, '\0');
    for (std::size_t k = 0; k < values.size(); ++k)
      std::copy(values[k].begin(), values[k].end(), buffer.begin() + k * size);
    write_raw_attribute(ctx, object, name, type.get(), space.get(), type.get(), buffer.data());
  }
}

H5T_class_t attribute_class(const Context& ctx, hid_t object, const std::string& name) {
  Handle attribute = open_attribute(ctx, object, name);
  Handle type =
      ctx.check(H5Aget_type(attribute.get()), H5Tclose, fmt::format("cannot get the type of attribute '{}'", name));
  return H5Tget_class(type.get());
}

std::int64_t read_int64_attribute(const Context& ctx, hid_t object, const std::string& name) {
  Handle attribute = open_attribute(ctx, object, name);
  if (attribute_element_count(ctx, attribute.get(), name) != 1)
    ctx.fail(fmt::format("attribute '{}' is not a scalar", name));
  std::int64_t value = 0;
  ctx.check(H5Aread(attribute.get(), H5T_NATIVE_INT64, &value), fmt::format("cannot read attribute '{}'", name));
  return value;
}

double read_double_attribute(const Context& ctx, hid_t object, const std::string& name) {
  Handle attribute = open_attribute(ctx, object, name);
  if (attribute_element_count(ctx, attribute.get(), name) != 1)
    ctx.fail(fmt::format("attribute '{}' is not a scalar", name));
  double value = 0.0;
  ctx.check(H5Aread(attribute.get(), H5T_NATIVE_DOUBLE, &value), fmt::format("cannot read attribute '{}'", name));
  return value;
}

std::vector<double> read_double_array_attribute(const Context& ctx, hid_t object, const std::string& name) {
  Handle attribute = open_attribute(ctx, object, name);
  std::vector<double> values(attribute_element_count(ctx, attribute.get(), name));
  ctx.check(H5Aread(attribute.get(), H5T_NATIVE_DOUBLE, values.data()),
            fmt::format("cannot read attribute '{}'", name));
  return values;
}

std::string read_string_attribute(const Context& ctx, hid_t object, const std::string& name) {
  Handle attribute = open_attribute(ctx, object, name);
  auto values = read_strings(ctx, attribute.get(), name);
  if (values.size() != 1) ctx.fail(fmt::format("attribute '{}' is not a single string", name));
  return values.front();
}

std::vector<std::string> read_string_array_attribute(const Context& ctx, hid_t object, const std::string& name) {
  Handle attribute = open_attribute(ctx, object, name);
  return read_strings(ctx, attribute.get(), name);
}

std::vector<std::string> attribute_names(const Context& ctx, hid_t object) {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5A_info_t*, void* out) -> herr_t {
    static_cast<std::vector<std::string>*>(out)->emplace_back(name);
    return 0;
  };
  hsize_t position = 0;
  ctx.check(H5Aiterate2(object, H5_INDEX_NAME, H5_ITER_INC, &position, collect, &names), "cannot list attributes");
  return names;
}

namespace {

/// A chunked dataset of `leading` unlimited dimensions (starting empty) followed by `item_dims`,
/// of about 64 KiB a chunk along the last unlimited dimension (at most `max_chunk_items` items),
/// one along the others; filled with `fill` (of `fill_type`) when given.
Handle create_extensible_dataset(const Context& ctx, hid_t parent, const std::string& name, hid_t file_type,
                                 std::size_t leading, std::span<const hsize_t> item_dims, hsize_t max_chunk_items,
                                 hid_t fill_type = -1, const void* fill = nullptr) {
  std::vector<hsize_t> dims(leading, 0), max_dims(leading, H5S_UNLIMITED), chunk(leading, 1);
  const hsize_t item_elements = std::accumulate(item_dims.begin(), item_dims.end(), hsize_t{1}, std::multiplies<>());
  const hsize_t item_bytes = std::max<hsize_t>(1, item_elements * H5Tget_size(file_type));
  chunk.back() = std::clamp<hsize_t>((hsize_t{64} << 10) / item_bytes, 1, max_chunk_items);
  for (hsize_t d : item_dims) {
    dims.push_back(d);
    max_dims.push_back(d);
    chunk.push_back(std::max<hsize_t>(d, 1));
  }
  Handle space = simple_space(ctx, dims, max_dims);
  Handle properties = ctx.check(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "cannot create dataset properties");
  ctx.check(H5Pset_chunk(properties.get(), static_cast<int>(chunk.size()), chunk.data()), "cannot set the chunk shape");
  if (fill != nullptr) ctx.check(H5Pset_fill_value(properties.get(), fill_type, fill), "cannot set the fill value");
  return ctx.check(H5Dcreate2(parent, name.c_str(), file_type, space.get(), H5P_DEFAULT, properties.get(), H5P_DEFAULT),
                   H5Dclose, fmt::format("cannot create dataset '{}'", name));
}

}  // namespace

Handle create_rows_dataset(const Context& ctx, hid_t parent, const std::string& name, hid_t file_type,
                           std::span<const hsize_t> item_dims) {
  // About 64 KiB a chunk: one snapshot row of a few thousand particles, thousands of scalar rows.
  return create_extensible_dataset(ctx, parent, name, file_type, 1, item_dims, 4096);
}

Handle create_ragged_rows_dataset(const Context& ctx, hid_t parent, const std::string& name, hid_t file_type,
                                  std::span<const hsize_t> item_dims, hid_t fill_type, const void* fill) {
  return create_extensible_dataset(ctx, parent, name, file_type, 2, item_dims, 8192, fill_type, fill);
}

void append_ragged_row(const Context& ctx, hid_t dataset, hid_t memory_type, const void* data, hsize_t items) {
  std::vector<hsize_t> dims = dimensions(ctx, dataset);
  if (dims.size() < 2) ctx.fail("a ragged row needs a dataset of rank 2 or more");
  const hsize_t row = dims[0];
  dims[0] += 1;
  dims[1] = std::max(dims[1], items);
  ctx.check(H5Dset_extent(dataset, dims.data()), "cannot extend a dataset");
  if (items == 0) return;
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = row;
  count[0] = 1;
  count[1] = items;
  Handle file_space = ctx.check(H5Dget_space(dataset), H5Sclose, "cannot get a dataset's dataspace");
  ctx.check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            "cannot select the new row");
  Handle memory_space = simple_space(ctx, count);
  ctx.check(H5Dwrite(dataset, memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, data),
            "cannot write a row");
}

void write_object_reference_attribute(const Context& ctx, hid_t object, const std::string& name, hid_t file,
                                      const std::string& target) {
  hobj_ref_t reference;
  ctx.check(H5Rcreate(&reference, file, target.c_str(), H5R_OBJECT, -1),
            fmt::format("cannot make a reference to '{}'", target));
  if (has_attribute(ctx, object, name))
    ctx.check(H5Adelete(object, name.c_str()), fmt::format("cannot replace attribute '{}'", name));
  Handle space = scalar_space(ctx);
  Handle attribute = ctx.check(H5Acreate2(object, name.c_str(), H5T_STD_REF_OBJ, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                               H5Aclose, fmt::format("cannot create attribute '{}'", name));
  ctx.check(H5Awrite(attribute.get(), H5T_STD_REF_OBJ, &reference), fmt::format("cannot write attribute '{}'", name));
}

std::vector<hsize_t> dimensions(const Context& ctx, hid_t dataset) {
  Handle space = ctx.check(H5Dget_space(dataset), H5Sclose, "cannot get a dataset's dataspace");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) ctx.fail("cannot get a dataset's rank");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) ctx.check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), "cannot get a dataset's shape");
  return dims;
}

hsize_t row_count(const Context& ctx, hid_t dataset) {
  const auto dims = dimensions(ctx, dataset);
  if (dims.empty()) ctx.fail("a scalar dataset has no rows");
  return dims[0];
}

void append_rows(const Context& ctx, hid_t dataset, hid_t memory_type, const void* data, hsize_t rows) {
  if (rows == 0) return;
  std::vector<hsize_t> dims = dimensions(ctx, dataset);
  if (dims.empty()) ctx.fail("cannot append rows to a scalar dataset");
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = dims[0];
  count[0] = rows;
  dims[0] += rows;
  ctx.check(H5Dset_extent(dataset, dims.data()), "cannot extend a dataset");
  Handle file_space = ctx.check(H5Dget_space(dataset), H5Sclose, "cannot get a dataset's dataspace");
  ctx.check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
            "cannot select the new rows");
  Handle memory_space = simple_space(ctx, count);
  ctx.check(H5Dwrite(dataset, memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, data),
            "cannot write rows");
}

void resize_rows(const Context& ctx, hid_t dataset, hsize_t rows) {
  std::vector<hsize_t> dims = dimensions(ctx, dataset);
  if (dims.empty()) ctx.fail("cannot resize a scalar dataset");
  if (dims[0] == rows) return;
  dims[0] = rows;
  ctx.check(H5Dset_extent(dataset, dims.data()), "cannot resize a dataset");
}

namespace {
template <class T>
std::vector<T> read_column(const Context& ctx, hid_t dataset, hid_t memory_type) {
  const auto dims = dimensions(ctx, dataset);
  if (dims.size() != 1) ctx.fail("expected a one-dimensional dataset");
  std::vector<T> values(dims[0]);
  if (!values.empty())
    ctx.check(H5Dread(dataset, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), "cannot read a dataset");
  return values;
}
}  // namespace

std::vector<std::int64_t> read_int64_column(const Context& ctx, hid_t dataset) {
  return read_column<std::int64_t>(ctx, dataset, H5T_NATIVE_INT64);
}

std::vector<double> read_double_column(const Context& ctx, hid_t dataset) {
  return read_column<double>(ctx, dataset, H5T_NATIVE_DOUBLE);
}

std::vector<double> read_double_values(const Context& ctx, hid_t dataset) {
  std::size_t count = 1;
  for (const hsize_t d : dimensions(ctx, dataset)) count *= d;
  std::vector<double> values(count);
  if (!values.empty())
    ctx.check(H5Dread(dataset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
              "cannot read a dataset");
  return values;
}

}  // namespace triax::hdf5
