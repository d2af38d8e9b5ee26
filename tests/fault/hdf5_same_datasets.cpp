// `hdf5_same_datasets A.h5 B.h5`: exit 0 when both files hold the same datasets (by path) with the
// same type, shape and bytes, else 1 naming the first difference. An independent reader for the
// fault-injection tests: it walks the files with the HDF5 C API alone, knowing nothing of Triax's
// layout (attributes, which hold the code version, are not compared).
#include <hdf5.h>

#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

namespace {

struct Dataset {
  std::string type;  // class, size and order
  std::vector<hsize_t> shape;
  std::vector<unsigned char> bytes;
};

herr_t collect(hid_t root, const char* name, const H5O_info_t* info, void* out) {
  if (info->type != H5O_TYPE_DATASET) return 0;
  auto& datasets = *static_cast<std::map<std::string, Dataset>*>(out);
  Dataset d;
  const hid_t dataset = H5Dopen2(root, name, H5P_DEFAULT);
  const hid_t type = H5Dget_type(dataset);
  const hid_t space = H5Dget_space(dataset);
  d.shape.resize(static_cast<std::size_t>(H5Sget_simple_extent_ndims(space)));
  H5Sget_simple_extent_dims(space, d.shape.data(), nullptr);
  const hid_t native = H5Tget_native_type(type, H5T_DIR_ASCEND);
  d.type = std::to_string(H5Tget_class(type)) + "/" + std::to_string(H5Tget_size(type)) + "/" +
           std::to_string(H5Tget_order(type));
  hsize_t elements = 1;
  for (hsize_t extent : d.shape) elements *= extent;
  d.bytes.resize(static_cast<std::size_t>(elements * H5Tget_size(native)));
  if (elements > 0 && H5Dread(dataset, native, H5S_ALL, H5S_ALL, H5P_DEFAULT, d.bytes.data()) < 0)
    d.type += "/unreadable";
  H5Tclose(native);
  H5Sclose(space);
  H5Tclose(type);
  H5Dclose(dataset);
  datasets.emplace(name, std::move(d));
  return 0;
}

bool read_file(const char* path, std::map<std::string, Dataset>& datasets) {
  const hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) {
    std::fprintf(stderr, "%s: cannot open\n", path);
    return false;
  }
  H5Ovisit(file, H5_INDEX_NAME, H5_ITER_INC, collect, &datasets);
  H5Fclose(file);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: hdf5_same_datasets A.h5 B.h5\n");
    return 2;
  }
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::map<std::string, Dataset> a, b;
  if (!read_file(argv[1], a) || !read_file(argv[2], b)) return 1;
  for (const auto& [name, dataset] : a) {
    const auto other = b.find(name);
    if (other == b.end()) {
      std::fprintf(stderr, "%s: only in %s\n", name.c_str(), argv[1]);
      return 1;
    }
    if (dataset.type != other->second.type || dataset.shape != other->second.shape ||
        dataset.bytes != other->second.bytes) {
      std::fprintf(stderr, "%s: differs (type %s against %s, %zu against %zu bytes)\n", name.c_str(),
                   dataset.type.c_str(), other->second.type.c_str(), dataset.bytes.size(), other->second.bytes.size());
      return 1;
    }
  }
  for (const auto& [name, dataset] : b)
    if (!a.count(name)) {
      std::fprintf(stderr, "%s: only in %s\n", name.c_str(), argv[2]);
      return 1;
    }
  std::printf("%zu datasets equal\n", a.size());
  return 0;
}
