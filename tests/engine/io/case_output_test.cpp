#include "engine/io/case_output.h"

#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "engine/io/hdf5_support.h"
#include "engine/particles/packing.h"

// The file is read back with the plain HDF5 C API (not the writer's helpers), and with h5py and
// an XML parser where available, so that the writer is checked against independent readers.

namespace triax {
namespace {

namespace fs = std::filesystem;

// --- an independent reader over the raw C API -------------------------------------------------

class ReadOnlyFile {
 public:
  explicit ReadOnlyFile(const fs::path& path) : id_(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) {}
  ~ReadOnlyFile() {
    if (id_ >= 0) H5Fclose(id_);
  }
  ReadOnlyFile(const ReadOnlyFile&) = delete;
  ReadOnlyFile& operator=(const ReadOnlyFile&) = delete;
  [[nodiscard]] bool is_open() const { return id_ >= 0; }

  [[nodiscard]] bool exists(const std::string& path) const {
    // H5Lexists needs every intermediate group to exist: walk the path.
    std::string prefix;
    std::stringstream parts(path);
    std::string part;
    while (std::getline(parts, part, '/')) {
      if (part.empty()) continue;
      prefix += "/" + part;
      if (H5Lexists(id_, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    }
    return true;
  }

  [[nodiscard]] std::vector<hsize_t> shape(const std::string& dataset) const {
    const hid_t d = H5Dopen2(id_, dataset.c_str(), H5P_DEFAULT);
    if (d < 0) return {};
    const hid_t space = H5Dget_space(d);
    std::vector<hsize_t> dims(static_cast<std::size_t>(H5Sget_simple_extent_ndims(space)));
    H5Sget_simple_extent_dims(space, dims.data(), nullptr);
    H5Sclose(space);
    H5Dclose(d);
    return dims;
  }

  template <class T>
  [[nodiscard]] std::vector<T> read(const std::string& dataset, hid_t memory_type) const {
    const auto dims = shape(dataset);
    hsize_t count = 1;
    for (hsize_t d : dims) count *= d;
    std::vector<T> values(count);
    const hid_t d = H5Dopen2(id_, dataset.c_str(), H5P_DEFAULT);
    if (count > 0) H5Dread(d, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
    H5Dclose(d);
    return values;
  }
  [[nodiscard]] std::vector<double> doubles(const std::string& dataset) const {
    return read<double>(dataset, H5T_NATIVE_DOUBLE);
  }
  [[nodiscard]] std::vector<std::int64_t> int64s(const std::string& dataset) const {
    return read<std::int64_t>(dataset, H5T_NATIVE_INT64);
  }
  [[nodiscard]] std::vector<std::int32_t> int32s(const std::string& dataset) const {
    return read<std::int32_t>(dataset, H5T_NATIVE_INT32);
  }

  [[nodiscard]] H5T_class_t attribute_class(const std::string& object, const std::string& name) const {
    const hid_t a = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    const hid_t type = H5Aget_type(a);
    const H5T_class_t type_class = H5Tget_class(type);
    H5Tclose(type);
    H5Aclose(a);
    return type_class;
  }

  template <class T>
  [[nodiscard]] std::vector<T> numeric_attribute(const std::string& object, const std::string& name,
                                                 hid_t memory_type) const {
    const hid_t a = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    if (a < 0) return {};
    const hid_t space = H5Aget_space(a);
    std::vector<T> values(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)));
    H5Aread(a, memory_type, values.data());
    H5Sclose(space);
    H5Aclose(a);
    return values;
  }

  [[nodiscard]] std::vector<std::string> string_attribute(const std::string& object, const std::string& name,
                                                          bool* variable_length = nullptr) const {
    if (H5Aexists_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT) <= 0) return {};
    const hid_t a = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    const hid_t space = H5Aget_space(a);
    const auto count = static_cast<std::size_t>(H5Sget_simple_extent_npoints(space));
    const hid_t type = H5Aget_type(a);
    std::vector<std::string> out;
    const bool is_variable = H5Tis_variable_str(type) > 0;
    if (variable_length != nullptr) *variable_length = is_variable;
    if (is_variable) {
      std::vector<char*> pointers(count);
      H5Aread(a, type, pointers.data());
      for (char* p : pointers) out.emplace_back(p);
      H5Dvlen_reclaim(type, space, H5P_DEFAULT, pointers.data());
    } else {
      const std::size_t size = H5Tget_size(type);
      std::vector<char> buffer(count * size);
      H5Aread(a, type, buffer.data());
      for (std::size_t k = 0; k < count; ++k) {
        const char* begin = buffer.data() + k * size;
        out.emplace_back(begin, std::find(begin, begin + size, '\0'));
      }
    }
    H5Tclose(type);
    H5Sclose(space);
    H5Aclose(a);
    return out;
  }

  /// File address of the object behind a path: two paths with one address are hard links.
  [[nodiscard]] haddr_t address(const std::string& path) const {
    H5O_info_t info{};
    if (H5Oget_info_by_name2(id_, path.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) return HADDR_UNDEF;
    return info.addr;
  }

 private:
  hid_t id_;
};

// --- a small XML reader, strict enough to reject malformed documents --------------------------

struct XmlNode {
  std::string name;
  std::map<std::string, std::string> attributes;
  std::string text;
  std::vector<XmlNode> children;

  [[nodiscard]] std::vector<const XmlNode*> all(const std::string& child_name) const {
    std::vector<const XmlNode*> out;
    for (const auto& c : children)
      if (c.name == child_name) out.push_back(&c);
    return out;
  }
  [[nodiscard]] const XmlNode& only(const std::string& child_name) const {
    const auto found = all(child_name);
    if (found.size() != 1) throw std::runtime_error("expected one <" + child_name + "> in <" + name + ">");
    return *found.front();
  }
};

class XmlReader {
 public:
  explicit XmlReader(std::string text) : text_(std::move(text)) {}

  XmlNode document() {
    skip_space();
    if (text_.compare(at_, 5, "<?xml") == 0) {
      const auto end = text_.find("?>", at_);
      if (end == std::string::npos) fail("unterminated XML declaration");
      at_ = end + 2;
    }
    skip_space_and_comments();
    XmlNode root = element();
    skip_space_and_comments();
    if (at_ != text_.size()) fail("content after the root element");
    return root;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("XML: " + what + " at offset " + std::to_string(at_));
  }
  void skip_space() {
    while (at_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[at_]))) ++at_;
  }
  void skip_space_and_comments() {
    skip_space();
    while (text_.compare(at_, 4, "<!--") == 0) {
      const auto end = text_.find("-->", at_);
      if (end == std::string::npos) fail("unterminated comment");
      at_ = end + 3;
      skip_space();
    }
  }
  std::string name() {
    const auto start = at_;
    while (at_ < text_.size() && (std::isalnum(static_cast<unsigned char>(text_[at_])) || text_[at_] == '_' ||
                                  text_[at_] == ':' || text_[at_] == '-' || text_[at_] == '.'))
      ++at_;
    if (at_ == start) fail("expected a name");
    return text_.substr(start, at_ - start);
  }
  static std::string unescaped(const std::string& s) {
    std::string out;
    for (std::size_t k = 0; k < s.size(); ++k) {
      if (s[k] != '&') {
        out += s[k];
        continue;
      }
      const auto end = s.find(';', k);
      const std::string entity = s.substr(k + 1, end - k - 1);
      const std::map<std::string, char> known{{"amp", '&'}, {"lt", '<'}, {"gt", '>'}, {"quot", '"'}, {"apos", '\''}};
      if (end == std::string::npos || !known.count(entity)) throw std::runtime_error("XML: bad entity in '" + s + "'");
      out += known.at(entity);
      k = end;
    }
    return out;
  }
  XmlNode element() {
    if (at_ >= text_.size() || text_[at_] != '<') fail("expected '<'");
    ++at_;
    XmlNode node;
    node.name = name();
    for (;;) {
      skip_space();
      if (at_ >= text_.size()) fail("unterminated start tag");
      if (text_.compare(at_, 2, "/>") == 0) {
        at_ += 2;
        return node;
      }
      if (text_[at_] == '>') {
        ++at_;
        break;
      }
      const std::string key = name();
      skip_space();
      if (at_ >= text_.size() || text_[at_] != '=') fail("expected '=' after attribute " + key);
      ++at_;
      skip_space();
      if (at_ >= text_.size() || text_[at_] != '"') fail("attribute values must be quoted");
      const auto end = text_.find('"', at_ + 1);
      if (end == std::string::npos) fail("unterminated attribute value");
      const std::string value = text_.substr(at_ + 1, end - at_ - 1);
      if (value.find('<') != std::string::npos) fail("'<' in an attribute value");
      if (!node.attributes.emplace(key, unescaped(value)).second) fail("duplicate attribute " + key);
      at_ = end + 1;
    }
    for (;;) {
      const auto next = text_.find('<', at_);
      if (next == std::string::npos) fail("unterminated element <" + node.name + ">");
      node.text += unescaped(text_.substr(at_, next - at_));
      at_ = next;
      if (text_.compare(at_, 4, "<!--") == 0) {
        skip_space_and_comments();
        continue;
      }
      if (text_.compare(at_, 2, "</") == 0) {
        at_ += 2;
        if (name() != node.name) fail("mismatched end tag for <" + node.name + ">");
        skip_space();
        if (at_ >= text_.size() || text_[at_] != '>') fail("expected '>'");
        ++at_;
        return node;
      }
      node.children.push_back(element());
    }
  }

  std::string text_;
  std::size_t at_ = 0;
};

std::vector<long long> integers_in(const std::string& text) {
  std::vector<long long> out;
  std::istringstream in(text);
  long long v = 0;
  while (in >> v) out.push_back(v);
  return out;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// --- test data -----------------------------------------------------------------------------

struct Particles {
  std::vector<Vec3> positions, velocities;
  std::vector<double> radii;
  Vec3 edges;
};

/// Values that differ per snapshot, particle and component, so a misplaced one shows.
Particles particles_at(int snapshot, std::size_t n) {
  Particles p;
  for (std::size_t i = 0; i < n; ++i) {
    const double base = 1e-3 * (snapshot + 1) + 1e-5 * static_cast<double>(i);
    p.positions.push_back({base, base + 1e-6, base + 2e-6});
    p.velocities.push_back({-base, 2 * base, 3 * base});
    p.radii.push_back(1e-4 + 1e-6 * static_cast<double>(i) + 1e-8 * snapshot);
  }
  p.edges = {4.25e-3 - 1e-5 * snapshot, 4.25e-3, 4.25e-3 + 1e-5 * snapshot};
  return p;
}

const std::vector<SeriesColumn> triaxial_columns{{"axial_strain", ""}, {"sigma_z", "Pa"}, {"bonds_intact", ""}};

std::vector<double> row_values(std::int64_t step) {
  return {1e-6 * static_cast<double>(step), 1e5 + static_cast<double>(step), static_cast<double>(1000 - step)};
}

BondBreak break_at(std::int64_t step) {
  return {.step = step,
          .time = 0.01 * static_cast<double>(step),
          .axial_strain = 1e-6 * static_cast<double>(step),
          .particle_i = step % 7,
          .particle_j = step % 7 + 3,
          .normal_force = -1e-3 * static_cast<double>(step),
          .tangential_force = 2e-4 * static_cast<double>(step),
          .overlap = -1e-9 * static_cast<double>(step)};
}

class CaseOutputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    directory_ = fs::temp_directory_path() / ("triax_case_output_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(directory_);
    fs::create_directories(directory_);
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(directory_, ignored);
  }
  [[nodiscard]] fs::path file(const std::string& name) const { return directory_ / name; }

  fs::path directory_;
};

// --- tests ---------------------------------------------------------------------------------

TEST_F(CaseOutputTest, RoundTripOfEveryDatasetAndAttribute) {
  const fs::path path = file("case.h5");
  constexpr std::size_t particles = 5;
  {
    CaseOutput out =
        CaseOutput::create(path, {.author = "Ada Lovelace", .creator_version = "0.1.0", .rows_per_write = 4});
    out.set_parameter("density_class", "loose");
    out.set_parameter("confining_pressure_Pa", 300e3);
    out.set_parameter("seed", 7);
    out.set_parameter("particles", std::int64_t{5206});
    out.set_parameter("seed", 8);  // replaced, not duplicated
    out.series().declare(triaxial_columns);
    for (std::int64_t step = 0; step < 10; ++step)
      out.series().append(step * 100, 0.5 * static_cast<double>(step), step < 4 ? "isotropic" : "shear",
                          row_values(step));
    for (int s = 0; s < 2; ++s) {
      const Particles p = particles_at(s, particles);
      out.append_snapshot(1000 * s, 10.0 * s, p.positions, p.velocities, p.radii, p.edges);
    }
    for (std::int64_t step : {150, 450, 650}) out.append_break(break_at(step));
    EXPECT_EQ(out.series().rows(), 10u);
    EXPECT_EQ(out.snapshots(), 2u);
    EXPECT_EQ(out.breaks(), 3u);
    out.close();
  }

  ReadOnlyFile f(path);
  ASSERT_TRUE(f.is_open());
  // /h5md metadata, fixed-length strings as H5MD asks
  EXPECT_EQ(f.numeric_attribute<int>("/h5md", "version", H5T_NATIVE_INT), (std::vector<int>{1, 1}));
  bool variable = true;
  EXPECT_EQ(f.string_attribute("/h5md/author", "name", &variable), std::vector<std::string>{"Ada Lovelace"});
  EXPECT_FALSE(variable);
  EXPECT_EQ(f.string_attribute("/h5md/creator", "name"), std::vector<std::string>{"triax"});
  EXPECT_EQ(f.string_attribute("/h5md/creator", "version"), std::vector<std::string>{"0.1.0"});
  EXPECT_EQ(f.numeric_attribute<int>("/h5md/modules/units", "version", H5T_NATIVE_INT), (std::vector<int>{1, 0}));
  EXPECT_EQ(f.string_attribute("/h5md/modules/units", "system"), std::vector<std::string>{"SI"});

  // /parameters, with their types
  EXPECT_EQ(f.string_attribute("/parameters", "density_class"), std::vector<std::string>{"loose"});
  EXPECT_EQ(f.attribute_class("/parameters", "confining_pressure_Pa"), H5T_FLOAT);
  EXPECT_EQ(f.numeric_attribute<double>("/parameters", "confining_pressure_Pa", H5T_NATIVE_DOUBLE),
            std::vector<double>{300e3});
  EXPECT_EQ(f.attribute_class("/parameters", "seed"), H5T_INTEGER);
  EXPECT_EQ(f.numeric_attribute<std::int64_t>("/parameters", "seed", H5T_NATIVE_INT64), std::vector<std::int64_t>{8});
  EXPECT_EQ(f.numeric_attribute<std::int64_t>("/parameters", "particles", H5T_NATIVE_INT64),
            std::vector<std::int64_t>{5206});

  // /observables: one element per column, step and time shared with /observables/stage
  EXPECT_EQ(f.string_attribute("/observables", "columns"),
            (std::vector<std::string>{"axial_strain", "sigma_z", "bonds_intact"}));
  EXPECT_EQ(f.string_attribute("/observables", "stage_names"), (std::vector<std::string>{"isotropic", "shear"}));
  std::vector<std::int64_t> steps;
  std::vector<double> times;
  std::vector<std::int32_t> codes;
  for (std::int64_t r = 0; r < 10; ++r) {
    steps.push_back(r * 100);
    times.push_back(0.5 * static_cast<double>(r));
    codes.push_back(r < 4 ? 0 : 1);
  }
  EXPECT_EQ(f.int64s("/observables/stage/step"), steps);
  EXPECT_EQ(f.doubles("/observables/stage/time"), times);
  EXPECT_EQ(f.int32s("/observables/stage/value"), codes);
  EXPECT_EQ(f.string_attribute("/observables/stage/time", "unit"), std::vector<std::string>{"s"});
  for (std::size_t c = 0; c < triaxial_columns.size(); ++c) {
    const std::string element = "/observables/" + triaxial_columns[c].name;
    EXPECT_EQ(f.shape(element + "/value"), std::vector<hsize_t>{10});
    std::vector<double> expected;
    for (std::int64_t r = 0; r < 10; ++r) expected.push_back(row_values(r)[c]);
    EXPECT_EQ(f.doubles(element + "/value"), expected) << element;
    EXPECT_EQ(f.address(element + "/step"), f.address("/observables/stage/step"));
    EXPECT_EQ(f.address(element + "/time"), f.address("/observables/stage/time"));
  }
  EXPECT_EQ(f.string_attribute("/observables/sigma_z/value", "unit"), std::vector<std::string>{"Pa"});
  EXPECT_TRUE(f.string_attribute("/observables/axial_strain/value", "unit").empty());

  // /particles/all: time-dependent elements sharing position's step and time
  EXPECT_EQ(f.int64s("/particles/all/position/step"), (std::vector<std::int64_t>{0, 1000}));
  EXPECT_EQ(f.doubles("/particles/all/position/time"), (std::vector<double>{0.0, 10.0}));
  for (const char* element : {"velocity", "radius", "id", "box/edges"}) {
    EXPECT_EQ(f.address(std::string("/particles/all/") + element + "/step"), f.address("/particles/all/position/step"))
        << element;
    EXPECT_EQ(f.address(std::string("/particles/all/") + element + "/time"), f.address("/particles/all/position/time"))
        << element;
  }
  EXPECT_EQ(f.shape("/particles/all/position/value"), (std::vector<hsize_t>{2, particles, 3}));
  EXPECT_EQ(f.shape("/particles/all/velocity/value"), (std::vector<hsize_t>{2, particles, 3}));
  EXPECT_EQ(f.shape("/particles/all/radius/value"), (std::vector<hsize_t>{2, particles}));
  EXPECT_EQ(f.shape("/particles/all/id/value"), (std::vector<hsize_t>{2, particles}));
  EXPECT_EQ(f.shape("/particles/all/box/edges/value"), (std::vector<hsize_t>{2, 3}));
  const auto positions = f.doubles("/particles/all/position/value");
  const auto velocities = f.doubles("/particles/all/velocity/value");
  const auto radii = f.doubles("/particles/all/radius/value");
  const auto ids = f.int64s("/particles/all/id/value");
  const auto edges = f.doubles("/particles/all/box/edges/value");
  for (int s = 0; s < 2; ++s) {
    const Particles p = particles_at(s, particles);
    for (std::size_t i = 0; i < particles; ++i) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(positions[(s * particles + i) * 3 + k], p.positions[i][k]);
        EXPECT_EQ(velocities[(s * particles + i) * 3 + k], p.velocities[i][k]);
      }
      EXPECT_EQ(radii[s * particles + i], p.radii[i]);
      EXPECT_EQ(ids[s * particles + i], static_cast<std::int64_t>(i));
    }
    for (int k = 0; k < 3; ++k) EXPECT_EQ(edges[s * 3 + k], p.edges[k]);
  }
  EXPECT_EQ(f.string_attribute("/particles/all/position/value", "unit"), std::vector<std::string>{"m"});
  EXPECT_EQ(f.string_attribute("/particles/all/velocity/value", "unit"), std::vector<std::string>{"m s-1"});
  EXPECT_EQ(f.string_attribute("/particles/all/radius/value", "unit"), std::vector<std::string>{"m"});
  EXPECT_EQ(f.string_attribute("/particles/all/box/edges/value", "unit"), std::vector<std::string>{"m"});
  EXPECT_EQ(f.numeric_attribute<int>("/particles/all/box", "dimension", H5T_NATIVE_INT), std::vector<int>{3});
  EXPECT_EQ(f.string_attribute("/particles/all/box", "boundary", &variable),
            (std::vector<std::string>{"periodic", "periodic", "periodic"}));
  EXPECT_FALSE(variable);

  // /bonds/breaks: eight columns of one length
  const std::vector<std::int64_t> break_steps{150, 450, 650};
  EXPECT_EQ(f.int64s("/bonds/breaks/step"), break_steps);
  std::vector<double> t, strain, fn, ft, overlap;
  std::vector<std::int64_t> pi, pj;
  for (std::int64_t step : break_steps) {
    const BondBreak b = break_at(step);
    t.push_back(b.time);
    strain.push_back(b.axial_strain);
    pi.push_back(b.particle_i);
    pj.push_back(b.particle_j);
    fn.push_back(b.normal_force);
    ft.push_back(b.tangential_force);
    overlap.push_back(b.overlap);
  }
  EXPECT_EQ(f.doubles("/bonds/breaks/time"), t);
  EXPECT_EQ(f.doubles("/bonds/breaks/axial_strain"), strain);
  EXPECT_EQ(f.int64s("/bonds/breaks/particle_i"), pi);
  EXPECT_EQ(f.int64s("/bonds/breaks/particle_j"), pj);
  EXPECT_EQ(f.doubles("/bonds/breaks/normal_force_N"), fn);
  EXPECT_EQ(f.doubles("/bonds/breaks/tangential_force_N"), ft);
  EXPECT_EQ(f.doubles("/bonds/breaks/overlap_m"), overlap);
  EXPECT_EQ(f.string_attribute("/bonds/breaks/normal_force_N", "unit"), std::vector<std::string>{"N"});
  EXPECT_EQ(f.string_attribute("/bonds/breaks/overlap_m", "unit"), std::vector<std::string>{"m"});
}

TEST_F(CaseOutputTest, ParametersReadBackWithTheirTypes) {
  const fs::path path = file("parameters.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    out.set_parameter("bond_strength_J_per_m2", 20.0);
    out.set_parameter("density_class", std::string("medium_dense"));
    out.set_parameter("seed", 42u);
  }
  CaseOutput out = CaseOutput::open_for_append(path);
  EXPECT_EQ(out.parameter("bond_strength_J_per_m2"), std::optional<ParameterValue>(20.0));
  EXPECT_EQ(out.parameter("density_class"), std::optional<ParameterValue>(std::string("medium_dense")));
  EXPECT_EQ(out.parameter("seed"), std::optional<ParameterValue>(std::int64_t{42}));
  EXPECT_EQ(out.parameter("absent"), std::nullopt);
  EXPECT_EQ(out.parameter_names(), (std::vector<std::string>{"bond_strength_J_per_m2", "density_class", "seed"}));
}

TEST_F(CaseOutputTest, CanonicalTextKeepsEveryPsdBinTypedWithUnits) {
  // Eight PSD classes (the reference PSD of docs/model.md) as a canonical text lists them, one line each.
  const std::vector<double> diameters{0.15e-3, 0.18e-3, 0.20e-3, 0.22e-3, 0.25e-3, 0.275e-3, 0.30e-3, 0.355e-3};
  const std::vector<double> counts{614, 911, 783, 811, 1027, 583, 318, 159};
  std::string text = "model=triax-model-3\nmaterial.young_modulus=70000000000\n";
  for (std::size_t k = 0; k < diameters.size(); ++k) text += fmt::format("psd={:.17g}:{:g}\n", diameters[k], counts[k]);
  text += "density=loose\nseed=7\nconfining_pressure=300000\nequilibration_steps=5000\n";
  const fs::path path = file("canonical.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    write_canonical_parameters(out, text);
  }
  CaseOutput out = CaseOutput::open_for_append(path);
  EXPECT_EQ(out.parameter_numbers("psd_diameter"), diameters);
  EXPECT_EQ(out.parameter_numbers("psd_count"), counts);
  EXPECT_EQ(out.parameter_unit("psd_diameter"), "m");
  EXPECT_EQ(out.parameter("confining_pressure"), std::optional<ParameterValue>(300e3));  // a float, not an integer
  EXPECT_EQ(out.parameter_unit("confining_pressure"), "Pa");
  EXPECT_EQ(out.parameter("seed"), std::optional<ParameterValue>(std::int64_t{7}));
  EXPECT_EQ(out.parameter("equilibration_steps"), std::optional<ParameterValue>(std::int64_t{5000}));
  EXPECT_EQ(out.parameter("density"), std::optional<ParameterValue>(std::string("loose")));
  EXPECT_EQ(out.parameter_unit("density"), "");
  EXPECT_EQ(out.parameter("psd"), std::nullopt);  // no scalar left holding only the last class
  out.close();
  // Read independently: the unit attribute is a fixed-length ASCII string (H5MD 1.1).
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t units = H5Gopen2(f, "parameters/units", H5P_DEFAULT);
  const hid_t attribute = H5Aopen(units, "confining_pressure", H5P_DEFAULT);
  const hid_t type = H5Aget_type(attribute);
  EXPECT_EQ(H5Tget_cset(type), H5T_CSET_ASCII);
  EXPECT_EQ(H5Tis_variable_str(type), 0);
  H5Tclose(type);
  H5Aclose(attribute);
  H5Gclose(units);
  H5Fclose(f);
}

TEST_F(CaseOutputTest, StrainXdmfTimesSnapshotsByAxialStrainAndDrawsTheCell) {
  // Rows every 10 steps with εa = 1e-6 × step (row_values); snapshots at steps 15 and 40: εa =
  // 1.5e-5 (between two rows, linear in step as at a constant strain rate) and 4e-5 (on a row).
  const fs::path path = file("strain.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    out.series().declare(triaxial_columns);
    for (std::int64_t step = 0; step <= 50; step += 10) {
      out.series().append(step, 0.1 * step, "shear", row_values(step));
      for (const int at : {15, 40})
        if (step == at - at % 10) {  // the snapshot follows the row before it, as in a run
          const Particles p = particles_at(at, 4);
          out.append_snapshot(at, 0.1 * at, p.positions, p.velocities, p.radii, p.edges);
        }
    }
    out.close();  // rewrites the side files with every row known
  }
  const fs::path strain_xdmf = path.parent_path() / "strain-strain.xdmf";
  const fs::path cell_xdmf = path.parent_path() / "strain-cell.xdmf";
  ASSERT_TRUE(fs::exists(strain_xdmf));
  ASSERT_TRUE(fs::exists(cell_xdmf));
  // No pairs were given: no bonds or contacts files.
  EXPECT_FALSE(fs::exists(path.parent_path() / "strain-bonds.xdmf"));
  EXPECT_FALSE(fs::exists(path.parent_path() / "strain-contacts.xdmf"));
  const XmlNode particles = XmlReader(read_text(strain_xdmf)).document();
  const XmlNode cells = XmlReader(read_text(cell_xdmf)).document();
  const auto particle_grids = particles.only("Domain").only("Grid").all("Grid");
  const auto cell_grids = cells.only("Domain").only("Grid").all("Grid");
  ASSERT_EQ(particle_grids.size(), 2u);
  ASSERT_EQ(cell_grids.size(), 2u);
  const std::vector<double> strains{15e-6, 40e-6};
  for (std::size_t k = 0; k < 2; ++k) {
    for (const XmlNode* grid : {particle_grids[k], cell_grids[k]}) {
      EXPECT_EQ(grid->attributes.at("GridType"), "Uniform");
      EXPECT_NEAR(std::stod(grid->only("Time").attributes.at("Value")), strains[k], 1e-18);
    }
    EXPECT_EQ(particle_grids[k]->only("Topology").attributes.at("TopologyType"), "Polyvertex");
    EXPECT_EQ(cell_grids[k]->only("Topology").attributes.at("TopologyType"), "Hexahedron");
    std::stringstream corners(cell_grids[k]->only("Geometry").only("DataItem").text);
    std::vector<double> xyz;
    for (double v; corners >> v;) xyz.push_back(v);
    ASSERT_EQ(xyz.size(), 24u);
    const Particles p = particles_at(k == 0 ? 15 : 40, 4);
    EXPECT_EQ(xyz[3 * 6 + 0], p.edges.x);  // corner 6 is (Lx, Ly, Lz)
    EXPECT_EQ(xyz[3 * 6 + 1], p.edges.y);
    EXPECT_EQ(xyz[3 * 6 + 2], p.edges.z);
  }
}

TEST_F(CaseOutputTest, ConnectivityRowsArePaddedAndASnapshotWithoutPairsDrawsOnePlaceholder) {
  // Snapshot 0: two bonds and three contacts; snapshot 1: no bond, one contact (the rows widen
  // and narrow); the stored rows hold exactly what was given, padded with −1 and NaN.
  const fs::path path = file("pairs.h5");
  const auto pair = [](std::int64_t a, std::int64_t b, std::int32_t image_z) {
    return ParticlePair{a, b, {0, 0, image_z}};
  };
  ContactNetwork first{.bonds = {pair(0, 1, 0), pair(2, 3, -1)},
                       .contacts = {pair(0, 1, 0), pair(1, 2, 0), pair(2, 3, -1)},
                       .normal_forces = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}},
                       .tangential_forces = {{-1, 0, 0}, {0, -1, 0}, {0, 0, -1}}};
  ContactNetwork second{
      .bonds = {}, .contacts = {pair(3, 0, 1)}, .normal_forces = {{0.5, 0, 0}}, .tangential_forces = {{0, 0.25, 0}}};
  {
    CaseOutput out = CaseOutput::create(path);
    out.series().declare(triaxial_columns);
    for (std::int64_t step = 0; step <= 50; step += 10) {
      out.series().append(step, 0.1 * step, "shear", row_values(step));
      for (const int at : {15, 40})
        if (step == at - at % 10) {
          const Particles p = particles_at(at, 4);
          out.append_snapshot(at, 0.1 * at, p.positions, p.velocities, p.radii, p.edges, at == 15 ? &first : &second);
        }
    }
    out.close();
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const auto read = [&](const char* name, hid_t type, auto* values, std::size_t size) {
    const hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    ASSERT_GE(d, 0) << name;
    const hid_t space = H5Dget_space(d);
    EXPECT_EQ(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)), size) << name;
    H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values);
    H5Sclose(space);
    H5Dclose(d);
  };
  std::int64_t bond_counts[2], bonds[2][2][2], contact_counts[2], contacts[2][3][2];
  std::int32_t images[2][3][3];
  double normal[2][3][3];
  read("/connectivity/bonds/count", H5T_NATIVE_INT64, bond_counts, 2);
  read("/connectivity/bonds/value", H5T_NATIVE_INT64, bonds, 8);
  read("/connectivity/contacts/count", H5T_NATIVE_INT64, contact_counts, 2);
  read("/connectivity/contacts/value", H5T_NATIVE_INT64, contacts, 12);
  read("/connectivity/contacts/image", H5T_NATIVE_INT32, images, 18);
  read("/connectivity/contacts/normal_force", H5T_NATIVE_DOUBLE, normal, 18);
  H5Fclose(f);
  EXPECT_EQ(bond_counts[0], 2);
  EXPECT_EQ(bond_counts[1], 0);
  EXPECT_EQ(contact_counts[0], 3);
  EXPECT_EQ(contact_counts[1], 1);
  EXPECT_EQ(bonds[0][1][0], 2);
  EXPECT_EQ(bonds[0][1][1], 3);
  for (int k = 0; k < 2; ++k)
    for (int a = 0; a < 2; ++a) EXPECT_EQ(bonds[1][k][a], -1);  // snapshot 1 has no bonds
  EXPECT_EQ(contacts[1][0][0], 3);
  EXPECT_EQ(contacts[1][0][1], 0);
  EXPECT_EQ(contacts[1][2][0], -1);
  EXPECT_EQ(images[0][2][2], -1);
  EXPECT_EQ(images[1][0][2], 1);
  EXPECT_EQ(normal[0][2][1], 8.0);
  EXPECT_EQ(normal[1][0][0], 0.5);
  EXPECT_TRUE(std::isnan(normal[1][1][0]));

  // The bonds' file: snapshot 0 two segments of its row, snapshot 1 one placeholder segment.
  const XmlNode document = XmlReader(read_text(path.parent_path() / "pairs-bonds.xdmf")).document();
  const auto grids = document.only("Domain").only("Grid").all("Grid");
  ASSERT_EQ(grids.size(), 2u);
  EXPECT_EQ(grids[0]->only("Topology").attributes.at("NumberOfElements"), "2");
  EXPECT_NE(grids[0]
                ->only("Topology")
                .only("DataItem")
                .text.find("pairs.h5:/connectivity/bonds/value|0 0 0:1 1 1:1 2 2:2 2 2"),
            std::string::npos)
      << grids[0]->only("Topology").only("DataItem").text;
  EXPECT_EQ(grids[1]->only("Topology").attributes.at("NumberOfElements"), "1");
  EXPECT_EQ(grids[1]->only("Topology").only("DataItem").attributes.at("Format"), "XML");
  EXPECT_EQ(grids[1]->only("Topology").only("DataItem").text, "0 0");
  const auto attributes = grids[1]->all("Attribute");
  ASSERT_EQ(attributes.size(), 1u);
  EXPECT_EQ(attributes[0]->attributes.at("Name"), "image");
  EXPECT_EQ(attributes[0]->only("DataItem").text, "0 0 0");
  // The contacts' file: one segment at snapshot 1, from its row, with both forces.
  const XmlNode contact_document = XmlReader(read_text(path.parent_path() / "pairs-contacts.xdmf")).document();
  const auto contact_grids = contact_document.only("Domain").only("Grid").all("Grid");
  ASSERT_EQ(contact_grids.size(), 2u);
  EXPECT_EQ(contact_grids[1]->only("Topology").attributes.at("NumberOfElements"), "1");
  EXPECT_EQ(contact_grids[1]->only("Topology").only("DataItem").attributes.at("Format"), "HDF");
  std::vector<std::string> names;
  for (const XmlNode* a : contact_grids[1]->all("Attribute")) names.push_back(a->attributes.at("Name"));
  EXPECT_EQ(names, (std::vector<std::string>{"image", "normal_force", "tangential_force"}));
}

TEST_F(CaseOutputTest, AppendAfterReopenContinuesEveryDataset) {
  const fs::path path = file("resumed.h5");
  constexpr std::size_t particles = 4;
  {
    CaseOutput out = CaseOutput::create(path, {.rows_per_write = 3});
    out.series().declare(triaxial_columns);
    for (std::int64_t r = 0; r < 5; ++r) out.series().append(r, 0.1 * r, r < 2 ? "isotropic" : "shear", row_values(r));
    const Particles p = particles_at(0, particles);
    out.append_snapshot(0, 0.0, p.positions, p.velocities, p.radii, p.edges);
    out.append_break(break_at(2));
    out.append_break(break_at(3));
  }
  {
    CaseOutput out = CaseOutput::open_for_append(path, 3);
    ASSERT_TRUE(out.series().declared());
    EXPECT_EQ(out.series().rows(), 5u);
    EXPECT_EQ(out.series().stage_names(), (std::vector<std::string>{"isotropic", "shear"}));
    EXPECT_EQ(out.snapshots(), 1u);
    EXPECT_EQ(out.breaks(), 2u);
    EXPECT_NO_THROW(out.series().declare(triaxial_columns));
    EXPECT_THROW(out.series().declare({{"axial_strain", ""}}), CaseOutputError);
    for (std::int64_t r = 5; r < 8; ++r) out.series().append(r, 0.1 * r, r < 7 ? "shear" : "unloading", row_values(r));
    const Particles p = particles_at(1, particles);
    out.append_snapshot(7, 0.7, p.positions, p.velocities, p.radii, p.edges);
    out.append_break(break_at(6));
  }
  ReadOnlyFile f(path);
  EXPECT_EQ(f.int64s("/observables/stage/step"), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6, 7}));
  EXPECT_EQ(f.int32s("/observables/stage/value"), (std::vector<std::int32_t>{0, 0, 1, 1, 1, 1, 1, 2}));
  EXPECT_EQ(f.string_attribute("/observables", "stage_names"),
            (std::vector<std::string>{"isotropic", "shear", "unloading"}));
  std::vector<double> sigma_z;
  for (std::int64_t r = 0; r < 8; ++r) sigma_z.push_back(row_values(r)[1]);
  EXPECT_EQ(f.doubles("/observables/sigma_z/value"), sigma_z);
  EXPECT_EQ(f.int64s("/particles/all/position/step"), (std::vector<std::int64_t>{0, 7}));
  EXPECT_EQ(f.shape("/particles/all/position/value"), (std::vector<hsize_t>{2, particles, 3}));
  EXPECT_EQ(f.doubles("/particles/all/radius/value")[particles], particles_at(1, particles).radii[0]);
  EXPECT_EQ(f.int64s("/bonds/breaks/step"), (std::vector<std::int64_t>{2, 3, 6}));
  EXPECT_EQ(f.int64s("/bonds/breaks/particle_j").size(), 3u);
}

TEST_F(CaseOutputTest, AFileWithoutSnapshotsHasTheCellOfEveryRowAsItsBox) {
  const fs::path path = file("no-snapshots.h5");
  const std::vector<SeriesColumn> columns = {{"q", "Pa"}, {"cell_x", "m"}, {"cell_y", "m"}, {"cell_z", "m"}};
  // The cell of row r: (1 + r/8, 2 − r/16, 3 − r/4) mm.
  const auto row = [](std::int64_t r) {
    const double k = static_cast<double>(r);
    return std::vector<double>{1e3 * k, 1e-3 * (1.0 + k / 8), 1e-3 * (2.0 - k / 16), 1e-3 * (3.0 - k / 4)};
  };
  {
    CaseOutput out = CaseOutput::create(path, {.rows_per_write = 2});
    out.series().declare(columns);
    for (std::int64_t r = 0; r < 3; ++r) out.series().append(10 * r, 0.1 * r, "shear", row(r));
  }
  {
    ReadOnlyFile f(path);
    EXPECT_EQ(f.shape("/particles/all/box/edges/value"), (std::vector<hsize_t>{3, 3}));
  }
  {
    CaseOutput out = CaseOutput::open_for_append(path, 2);  // continued: the box follows every row
    out.series().declare(columns);
    for (std::int64_t r = 3; r < 5; ++r) out.series().append(10 * r, 0.1 * r, "shear", row(r));
  }
  ReadOnlyFile f(path);
  std::vector<double> expected;
  for (std::int64_t r = 0; r < 5; ++r)
    for (int k = 1; k <= 3; ++k) expected.push_back(row(r)[k]);
  EXPECT_EQ(f.shape("/particles/all/box/edges/value"), (std::vector<hsize_t>{5, 3}));
  EXPECT_EQ(f.doubles("/particles/all/box/edges/value"), expected);
  EXPECT_EQ(f.address("/particles/all/box/edges/step"), f.address("/observables/stage/step"));
  EXPECT_EQ(f.address("/particles/all/box/edges/time"), f.address("/observables/stage/time"));
  EXPECT_EQ(f.string_attribute("/particles/all/box/edges/value", "unit"), std::vector<std::string>{"m"});
  EXPECT_EQ(f.string_attribute("/particles/all/box", "boundary"),
            (std::vector<std::string>{"periodic", "periodic", "periodic"}));
}

TEST_F(CaseOutputTest, UnitAttributesAreFixedLengthAscii) {
  const fs::path path = file("units.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    write_canonical_parameters(out, "confining_pressure=300000\npsd=0.001:3\n");
    out.series().declare({{"q", "Pa"}, {"cell_x", "m"}, {"cell_y", "m"}, {"cell_z", "m"}});
    out.series().append(0, 0.0, "shear", {1.0, 1e-3, 1e-3, 1e-3});
    BondBreak b{};
    out.append_break(b);
  }
  const hid_t file_id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file_id, 0);
  int checked = 0;
  // Every attribute named `unit` anywhere, and every attribute of /parameters/units.
  const auto check = [&](hid_t object, const std::string& where, const std::string& attribute) {
    const hid_t a = H5Aopen(object, attribute.c_str(), H5P_DEFAULT);
    const hid_t type = H5Aget_type(a);
    EXPECT_EQ(H5Tget_class(type), H5T_STRING) << where;
    EXPECT_EQ(H5Tis_variable_str(type), 0) << where;
    EXPECT_EQ(H5Tget_cset(type), H5T_CSET_ASCII) << where;
    H5Tclose(type);
    H5Aclose(a);
    ++checked;
  };
  struct Walk {
    decltype(check)* checker;
  } walk{&check};
  H5Ovisit2(
      file_id, H5_INDEX_NAME, H5_ITER_NATIVE,
      [](hid_t root, const char* name, const H5O_info_t* info, void* data) -> herr_t {
        auto& w = *static_cast<Walk*>(data);
        const hid_t object = H5Oopen(root, name, H5P_DEFAULT);
        const std::string where(name);
        for (hsize_t k = 0; k < info->num_attrs; ++k) {
          char attribute[256];
          H5Aget_name_by_idx(root, name, H5_INDEX_NAME, H5_ITER_NATIVE, k, attribute, sizeof attribute, H5P_DEFAULT);
          if (std::string(attribute) == "unit" || where == "parameters/units" ||
              (where == "h5md/modules/units" && std::string(attribute) == "system"))
            (*w.checker)(object, where + "@" + attribute, attribute);
        }
        H5Oclose(object);
        return 0;
      },
      &walk, H5O_INFO_NUM_ATTRS);
  H5Fclose(file_id);
  EXPECT_GE(checked, 8);  // confining_pressure, psd_diameter, q, cell_*, time, breaks' units, system
}

TEST_F(CaseOutputTest, TruncateAfterDropsLaterRowsOfEveryTable) {
  const fs::path path = file("truncated.h5");
  {
    CaseOutput out = CaseOutput::create(path, {.rows_per_write = 4});
    out.series().declare(triaxial_columns);
    for (std::int64_t step = 0; step <= 900; step += 100)
      out.series().append(step, 1e-3 * step, "shear", row_values(step));
    for (std::int64_t step : {0, 500, 900}) {
      const Particles p = particles_at(static_cast<int>(step / 100), 3);
      out.append_snapshot(step, 1e-3 * step, p.positions, p.velocities, p.radii, p.edges);
    }
    for (std::int64_t step : {150, 450, 500, 650}) out.append_break(break_at(step));
  }
  {
    CaseOutput out = CaseOutput::open_for_append(path);
    out.truncate_after(500);
    EXPECT_EQ(out.series().rows(), 6u);
    EXPECT_EQ(out.snapshots(), 2u);
    EXPECT_EQ(out.breaks(), 3u);
    EXPECT_THROW(out.series().append(400, 0.4, "shear", row_values(400)), CaseOutputError);
    out.series().append(600, 0.6, "shear", row_values(600));
    out.append_break(break_at(550));
  }
  ReadOnlyFile f(path);
  EXPECT_EQ(f.int64s("/observables/stage/step"), (std::vector<std::int64_t>{0, 100, 200, 300, 400, 500, 600}));
  EXPECT_EQ(f.shape("/observables/bonds_intact/value"), std::vector<hsize_t>{7});
  EXPECT_EQ(f.doubles("/observables/bonds_intact/value").back(), row_values(600)[2]);
  EXPECT_EQ(f.int64s("/particles/all/position/step"), (std::vector<std::int64_t>{0, 500}));
  for (const char* dataset :
       {"/particles/all/position/value", "/particles/all/velocity/value", "/particles/all/radius/value",
        "/particles/all/id/value", "/particles/all/box/edges/value", "/connectivity/bonds/value",
        "/connectivity/bonds/image", "/connectivity/bonds/count", "/connectivity/contacts/value",
        "/connectivity/contacts/image", "/connectivity/contacts/count", "/connectivity/contacts/normal_force",
        "/connectivity/contacts/tangential_force"})
    EXPECT_EQ(f.shape(dataset)[0], 2u) << dataset;
  EXPECT_EQ(f.int64s("/bonds/breaks/step"), (std::vector<std::int64_t>{150, 450, 500, 550}));
  EXPECT_EQ(f.doubles("/bonds/breaks/overlap_m").size(), 4u);
  const XmlNode xdmf = XmlReader(read_text(path.parent_path() / "truncated.xdmf")).document();
  EXPECT_EQ(xdmf.only("Domain").only("Grid").all("Grid").size(), 2u);
}

TEST_F(CaseOutputTest, TruncateAfterAlsoDropsBufferedRows) {
  CaseOutput out = CaseOutput::create(file("buffered.h5"), {.rows_per_write = 1000});
  out.series().declare(triaxial_columns);
  for (std::int64_t step = 0; step < 10; ++step) out.series().append(step, 0.0, "shear", row_values(step));
  out.truncate_after(4);
  EXPECT_EQ(out.series().rows(), 5u);
  out.close();
  ReadOnlyFile f(file("buffered.h5"));
  EXPECT_EQ(f.int64s("/observables/stage/step"), (std::vector<std::int64_t>{0, 1, 2, 3, 4}));
}

// A checkpoint at a stage's end comes before the next stage's first row of the same step: that
// row is recorded again by the resumed run, so the count of rows of that step at the checkpoint
// decides, not the step alone.
TEST_F(CaseOutputTest, TruncateAfterKeepsOnlyTheRowsRecordedBeforeTheCheckpoint) {
  const fs::path path = file("same-step.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    out.series().declare(triaxial_columns);
    out.series().append(10, 0.0, "compression to confinement", row_values(10));
    out.series().append(20, 0.0, "compression to confinement", row_values(20));
    out.series().append(20, 0.0, "shear", row_values(21));  // the shear's first row, after the checkpoint
    out.series().append(30, 0.0, "shear", row_values(30));
    out.flush();
    out.truncate_after(20, 1);  // the checkpoint at step 20 was taken with 1 row of step 20 recorded
    EXPECT_EQ(out.series().rows(), 2u);
    out.series().append(20, 0.0, "shear", row_values(21));  // the resumed run records it again
  }
  ReadOnlyFile f(path);
  EXPECT_EQ(f.int64s("/observables/stage/step"), (std::vector<std::int64_t>{10, 20, 20}));
  EXPECT_EQ(f.doubles("/observables/sigma_z/value").back(), row_values(21)[1]);
}

TEST_F(CaseOutputTest, ReopeningCutsATableToItsCommonLength) {
  // A kill between extending one column and the next leaves a table ragged.
  const fs::path path = file("ragged.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    out.series().declare(triaxial_columns);
    for (std::int64_t step = 0; step < 4; ++step) out.series().append(step, 0.0, "shear", row_values(step));
    out.append_break(break_at(1));
  }
  for (const char* dataset : {"/observables/sigma_z/value", "/bonds/breaks/overlap_m"}) {
    const hid_t file_id = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    const hid_t d = H5Dopen2(file_id, dataset, H5P_DEFAULT);
    const hsize_t longer[1] = {7};
    ASSERT_GE(H5Dset_extent(d, longer), 0);
    H5Dclose(d);
    H5Fclose(file_id);
  }
  {
    CaseOutput out = CaseOutput::open_for_append(path);
    EXPECT_EQ(out.series().rows(), 4u);
    EXPECT_EQ(out.breaks(), 1u);
  }
  ReadOnlyFile f(path);
  EXPECT_EQ(f.shape("/observables/sigma_z/value"), std::vector<hsize_t>{4});
  EXPECT_EQ(f.shape("/bonds/breaks/overlap_m"), std::vector<hsize_t>{1});
}

TEST_F(CaseOutputTest, FlushedRowsSurviveKill9) {
  const fs::path path = file("killed.h5");
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(ready[0]);
    try {
      CaseOutput out = CaseOutput::create(path, {.rows_per_write = 1000});
      out.set_parameter("case", "killed");
      out.series().declare(triaxial_columns);
      for (std::int64_t step = 0; step < 10; ++step) out.series().append(step, 0.0, "shear", row_values(step));
      const Particles p = particles_at(0, 6);
      out.append_snapshot(3, 0.3, p.positions, p.velocities, p.radii, p.edges);
      out.append_break(break_at(4));
      out.flush();
      for (std::int64_t step = 10; step < 15; ++step) out.series().append(step, 0.0, "shear", row_values(step));
      const char byte = 'x';
      if (::write(ready[1], &byte, 1) != 1) ::_exit(3);
      for (;;) ::pause();  // killed here, the last five rows still in memory
    } catch (...) {
      ::_exit(2);
    }
  }
  ::close(ready[1]);
  char byte = 0;
  ASSERT_EQ(::read(ready[0], &byte, 1), 1) << "the writer died before flushing";
  ::close(ready[0]);
  ::kill(child, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);

  {
    ReadOnlyFile f(path);
    ASSERT_TRUE(f.is_open()) << "a file flushed before kill -9 must open";
    EXPECT_EQ(f.int64s("/observables/stage/step"), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
    EXPECT_EQ(f.shape("/observables/axial_strain/value"), std::vector<hsize_t>{10});
    EXPECT_EQ(f.doubles("/observables/sigma_z/value")[9], row_values(9)[1]);
    EXPECT_EQ(f.shape("/particles/all/position/value"), (std::vector<hsize_t>{1, 6, 3}));
    EXPECT_EQ(f.int64s("/bonds/breaks/step"), std::vector<std::int64_t>{4});
    EXPECT_EQ(f.string_attribute("/parameters", "case"), std::vector<std::string>{"killed"});
  }
  CaseOutput resumed = CaseOutput::open_for_append(path);
  EXPECT_EQ(resumed.series().rows(), 10u);
  resumed.series().append(10, 0.0, "shear", row_values(10));
  resumed.close();
  ReadOnlyFile f(path);
  EXPECT_EQ(f.shape("/observables/axial_strain/value"), std::vector<hsize_t>{11});
}

TEST_F(CaseOutputTest, XdmfIsWellFormedAndPointsAtTheSnapshotRows) {
  const fs::path path = file("snapshots.h5");
  constexpr std::size_t particles = 4;
  const std::vector<double> times{0.0, 2.5, 5.0};
  {
    CaseOutput out = CaseOutput::create(path);
    for (int s = 0; s < 3; ++s) {
      const Particles p = particles_at(s, particles);
      Packing packing{.cell_edges = p.edges, .positions = p.positions, .radii = p.radii, .velocities = p.velocities};
      out.append_snapshot(100 * s, times[s], packing);
    }
    EXPECT_EQ(out.xdmf_path(), path.parent_path() / "snapshots.xdmf");
  }
  const XmlNode root = XmlReader(read_text(path.parent_path() / "snapshots.xdmf")).document();
  ASSERT_EQ(root.name, "Xdmf");
  const XmlNode& collection = root.only("Domain").only("Grid");
  EXPECT_EQ(collection.attributes.at("GridType"), "Collection");
  EXPECT_EQ(collection.attributes.at("CollectionType"), "Temporal");
  const auto grids = collection.all("Grid");
  ASSERT_EQ(grids.size(), 3u);

  ReadOnlyFile f(path);
  // An XDMF 3 HDF item selecting one snapshot row: "file:/dataset|start:stride:count:dataspace".
  auto check_row_item = [&](const XmlNode& item, std::size_t row, const std::string& dataset,
                            const std::vector<long long>& item_shape) {
    EXPECT_EQ(item.attributes.at("Format"), "HDF");
    EXPECT_EQ(item.attributes.at("Precision"), "8");
    EXPECT_EQ(integers_in(item.attributes.at("Dimensions")), item_shape);
    std::string text = item.text;
    text.erase(std::remove(text.begin(), text.end(), '\n'), text.end());
    const auto bar = text.find('|');
    ASSERT_NE(bar, std::string::npos) << text;
    EXPECT_EQ(text.substr(0, bar), "snapshots.h5:" + dataset);
    std::vector<std::vector<long long>> selection;
    std::stringstream parts(text.substr(bar + 1));
    std::string part;
    while (std::getline(parts, part, ':')) selection.push_back(integers_in(part));
    ASSERT_EQ(selection.size(), 4u) << text;
    std::vector<long long> start(item_shape.size() + 1, 0), stride(item_shape.size() + 1, 1), count{1};
    start[0] = static_cast<long long>(row);
    count.insert(count.end(), item_shape.begin(), item_shape.end());
    EXPECT_EQ(selection[0], start);
    EXPECT_EQ(selection[1], stride);
    EXPECT_EQ(selection[2], count);
    ASSERT_TRUE(f.exists(dataset)) << dataset;
    std::vector<long long> actual;
    for (hsize_t d : f.shape(dataset)) actual.push_back(static_cast<long long>(d));
    EXPECT_EQ(selection[3], actual) << dataset;
  };
  const long long n = particles;
  for (std::size_t row = 0; row < grids.size(); ++row) {
    const XmlNode& grid = *grids[row];
    EXPECT_DOUBLE_EQ(std::stod(grid.only("Time").attributes.at("Value")), times[row]);
    const XmlNode& topology = grid.only("Topology");
    EXPECT_EQ(topology.attributes.at("TopologyType"), "Polyvertex");
    EXPECT_EQ(topology.attributes.at("NumberOfElements"), std::to_string(particles));
    EXPECT_EQ(topology.attributes.at("NodesPerElement"), "1");
    check_row_item(topology.only("DataItem"), row, "/particles/all/id/value", {n});
    const XmlNode& geometry = grid.only("Geometry");
    EXPECT_EQ(geometry.attributes.at("GeometryType"), "XYZ");
    check_row_item(geometry.only("DataItem"), row, "/particles/all/position/value", {n, 3});
    std::map<std::string, const XmlNode*> attributes;
    for (const XmlNode* a : grid.all("Attribute")) attributes[a->attributes.at("Name")] = a;
    ASSERT_TRUE(attributes.count("radius") && attributes.count("velocity"));
    EXPECT_EQ(attributes["radius"]->attributes.at("Center"), "Node");
    EXPECT_EQ(attributes["radius"]->attributes.at("AttributeType"), "Scalar");
    EXPECT_EQ(attributes["velocity"]->attributes.at("AttributeType"), "Vector");
    check_row_item(attributes["radius"]->only("DataItem"), row, "/particles/all/radius/value", {n});
    check_row_item(attributes["velocity"]->only("DataItem"), row, "/particles/all/velocity/value", {n, 3});
  }
}

TEST_F(CaseOutputTest, XmlReaderRejectsMalformedDocuments) {
  // The checker above is only worth something if it can fail.
  EXPECT_THROW(XmlReader("<a><b></a>").document(), std::runtime_error);
  EXPECT_THROW(XmlReader("<a x=1/>").document(), std::runtime_error);
  EXPECT_THROW(XmlReader("<a>&bogus;</a>").document(), std::runtime_error);
  EXPECT_NO_THROW(XmlReader("<?xml version=\"1.0\"?><a x=\"1\"><!-- c --><b/>t</a>").document());
}

TEST_F(CaseOutputTest, H5pyReadsTheFileAndTheXdmfReferences) {
  if (std::system("/usr/bin/python3 -c 'import h5py, numpy' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 cannot import h5py";
  const fs::path path = file("h5py.h5");
  {
    CaseOutput out = CaseOutput::create(path);
    out.set_parameter("density_class", "loose");
    out.series().declare(triaxial_columns);
    for (std::int64_t step = 0; step < 7; ++step)
      out.series().append(step, 0.1 * step, step < 3 ? "iso" : "shear", row_values(step));
    for (int s = 0; s < 2; ++s) {
      const Particles p = particles_at(s, 9);
      out.append_snapshot(s, s, p.positions, p.velocities, p.radii, p.edges);
    }
    out.append_break(break_at(5));
  }
  const fs::path script = file("check.py");
  std::ofstream(script) << R"PY(
import sys, os, h5py, numpy as np
import xml.etree.ElementTree as ET
h5_path, xdmf_path = sys.argv[1], sys.argv[2]
with h5py.File(h5_path, "r") as f:
    assert list(f["h5md"].attrs["version"]) == [1, 1]
    assert f["parameters"].attrs["density_class"] == "loose"
    assert f["particles/all/position/value"].shape == (2, 9, 3)
    assert f["particles/all/velocity/value"].shape == (2, 9, 3)
    assert f["particles/all/radius/value"].shape == (2, 9)
    assert f["particles/all/box/edges/value"].shape == (2, 3)
    assert [b.decode() if isinstance(b, bytes) else b for b in f["particles/all/box"].attrs["boundary"]] == ["periodic"] * 3
    names = list(f["observables"].attrs["columns"])
    assert names == ["axial_strain", "sigma_z", "bonds_intact"], names
    for name in names:
        assert f["observables"][name]["value"].shape == (7,)
        assert f["observables"][name]["step"].shape == (7,)
    stages = list(f["observables"].attrs["stage_names"])
    labels = [stages[c] for c in f["observables/stage/value"][()]]
    assert labels == ["iso"] * 3 + ["shear"] * 4, labels
    assert f["observables/sigma_z/value"].attrs["unit"] == b"Pa"  # fixed-length ASCII (H5MD 1.1): bytes
    assert f["bonds/breaks/particle_j"].shape == (1,)
    root = ET.parse(xdmf_path).getroot()
    grids = root.find("Domain").find("Grid").findall("Grid")
    assert len(grids) == 2
    items = list(root.iter("DataItem"))
    assert len(items) == 2 * 4, len(items)
    for item in items:
        assert item.get("Format") == "HDF"
        reference, selection = item.text.strip().split("|")
        file_name, dataset = reference.split(":")
        assert os.path.join(os.path.dirname(xdmf_path), file_name) == h5_path, file_name
        start, stride, count, dataspace = [tuple(int(v) for v in g.split()) for g in selection.split(":")]
        assert f[dataset].shape == dataspace, (dataset, f[dataset].shape, dataspace)
        shape = tuple(int(d) for d in item.get("Dimensions").split())
        assert count == (1,) + shape and set(stride) == {1}, (count, shape, stride)
        assert f[dataset][start[0]].shape == shape
print("ok")
)PY";
  const std::string command = "/usr/bin/python3 " + script.string() + " " + path.string() + " " +
                              (path.parent_path() / "h5py.xdmf").string() + " > " + file("check.log").string() +
                              " 2>&1";
  const int status = std::system(command.c_str());
  EXPECT_EQ(status, 0) << read_text(file("check.log"));
}

TEST_F(CaseOutputTest, CasesWriteConcurrentlyFromThreads) {
  constexpr int cases = 4;
  constexpr std::int64_t rows = 300;
  std::vector<std::thread> writers;
  std::vector<std::string> failures(cases);
  for (int c = 0; c < cases; ++c) {
    writers.emplace_back([&, c] {
      try {
        CaseOutput out = CaseOutput::create(file("thread" + std::to_string(c) + ".h5"), {.rows_per_write = 8});
        out.set_parameter("case", static_cast<std::int64_t>(c));
        out.series().declare(triaxial_columns);
        for (std::int64_t step = 0; step < rows; ++step) {
          out.series().append(step, 0.0, "shear", row_values(step + c));
          if (step % 100 == 0) {
            const Particles p = particles_at(c, 50);
            out.append_snapshot(step, 0.0, p.positions, p.velocities, p.radii, p.edges);
          }
          if (step % 10 == 0) out.append_break(break_at(step));
        }
      } catch (const std::exception& error) {
        failures[c] = error.what();
      }
    });
  }
  for (auto& w : writers) w.join();
  for (int c = 0; c < cases; ++c) {
    EXPECT_EQ(failures[c], "");
    ReadOnlyFile f(file("thread" + std::to_string(c) + ".h5"));
    const auto sigma_z = f.doubles("/observables/sigma_z/value");
    ASSERT_EQ(sigma_z.size(), static_cast<std::size_t>(rows));
    for (std::int64_t step = 0; step < rows; ++step) ASSERT_EQ(sigma_z[step], row_values(step + c)[1]);
    EXPECT_EQ(f.shape("/particles/all/position/value"), (std::vector<hsize_t>{3, 50, 3}));
    EXPECT_EQ(f.int64s("/bonds/breaks/step").size(), 30u);
    EXPECT_EQ(f.numeric_attribute<std::int64_t>("/parameters", "case", H5T_NATIVE_INT64), std::vector<std::int64_t>{c});
  }
}

TEST_F(CaseOutputTest, WritingWaitsForTheProcessWideHdf5Mutex) {
  // Serial HDF5 may survive a race by luck, so check the locking itself: while this thread holds
  // the mutex, a writer on another thread must not get anything done.
  std::atomic<bool> written{false};
  std::unique_lock<std::mutex> held(hdf5::library_mutex());
  std::thread writer([&] {
    CaseOutput out = CaseOutput::create(file("waiting.h5"));
    out.series().declare(triaxial_columns);
    out.series().append(0, 0.0, "shear", row_values(0));
    out.close();
    written = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_FALSE(written);
  EXPECT_FALSE(fs::exists(file("waiting.h5")));
  held.unlock();
  writer.join();
  EXPECT_TRUE(written);
  ReadOnlyFile f(file("waiting.h5"));
  EXPECT_EQ(f.shape("/observables/sigma_z/value"), std::vector<hsize_t>{1});
}

TEST_F(CaseOutputTest, ErrorsNameTheFileAndWhatFailed) {
  const fs::path path = file("errors.h5");
  auto message_of = [](auto&& action) {
    try {
      action();
    } catch (const CaseOutputError& error) {
      return std::string(error.what());
    }
    return std::string("no error");
  };
  CaseOutput out = CaseOutput::create(path);
  const std::string exists = message_of([&] { CaseOutput::create(path); });
  EXPECT_NE(exists.find(path.string()), std::string::npos) << exists;
  EXPECT_NE(exists.find("exist"), std::string::npos) << exists;

  const std::string missing = message_of([&] { CaseOutput::open_for_append(file("missing.h5")); });
  EXPECT_NE(missing.find(file("missing.h5").string()), std::string::npos) << missing;

  EXPECT_NE(message_of([&] { out.series().append(0, 0.0, "shear", {1.0}); }).find("declared"), std::string::npos);
  EXPECT_NE(message_of([&] { out.series().declare({{"stage", ""}}); }).find("reserved"), std::string::npos);
  EXPECT_NE(message_of([&] { out.series().declare({{"a/b", ""}}); }).find("a/b"), std::string::npos);
  EXPECT_NE(message_of([&] { out.series().declare({{"x", ""}, {"x", ""}}); }).find("twice"), std::string::npos);
  out.series().declare(triaxial_columns);
  const std::string width = message_of([&] { out.series().append(0, 0.0, "shear", {1.0}); });
  EXPECT_NE(width.find("1 values for 3 columns"), std::string::npos) << width;
  EXPECT_NE(width.find(path.string()), std::string::npos) << width;

  const Particles p = particles_at(0, 3);
  const std::vector<double> two_radii{1e-4, 1e-4};
  EXPECT_NE(message_of([&] { out.append_snapshot(0, 0.0, p.positions, {}, two_radii, p.edges); }).find("must agree"),
            std::string::npos);
  out.append_snapshot(5, 0.0, p.positions, {}, p.radii, p.edges);
  const Particles more = particles_at(0, 4);
  EXPECT_NE(
      message_of([&] { out.append_snapshot(6, 0.0, more.positions, {}, more.radii, more.edges); }).find("4 particles"),
      std::string::npos);
  EXPECT_NE(message_of([&] { out.append_snapshot(4, 0.0, p.positions, {}, p.radii, p.edges); }).find("truncate_after"),
            std::string::npos);
  out.close();
  EXPECT_THROW(out.flush(), CaseOutputError);

  // Not a case file: a plain HDF5 file.
  const fs::path plain = file("plain.h5");
  H5Fclose(H5Fcreate(plain.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  EXPECT_NE(message_of([&] { CaseOutput::open_for_append(plain); }).find("not a triax case file"), std::string::npos);

  // overwrite replaces the file and its stale side file.
  CaseOutput replaced = CaseOutput::create(path, {.overwrite = true});
  EXPECT_FALSE(fs::exists(replaced.xdmf_path()));
  EXPECT_EQ(replaced.snapshots(), 0u);
}

TEST_F(CaseOutputTest, MovedOutputKeepsWriting) {
  const fs::path path = file("moved.h5");
  CaseOutput first = CaseOutput::create(path);
  first.series().declare(triaxial_columns);
  CaseOutput second = std::move(first);
  TimeSeries& series = second.series();
  series.append(1, 0.0, "shear", row_values(1));
  CaseOutput third = CaseOutput::create(file("other.h5"));
  third = std::move(second);  // closes other.h5, takes moved.h5
  third.series().append(2, 0.0, "shear", row_values(2));
  EXPECT_THROW(first.series(), CaseOutputError);
  third.close();
  ReadOnlyFile f(path);
  EXPECT_EQ(f.int64s("/observables/stage/step"), (std::vector<std::int64_t>{1, 2}));
  ReadOnlyFile other(file("other.h5"));
  EXPECT_TRUE(other.is_open());
}

}  // namespace
}  // namespace triax
