// What a real cemented case writes into its HDF5 file, read back with the HDF5 C API (not the
// writer under test): the author from TRIAX_AUTHOR, and with each snapshot the bond network and
// the contact forces (/connectivity), whose counts are the engine's bonds and contacts recorded in
// the time series at that step, and whose forces and branch vectors give back the recorded σzz by
// Love–Weber (docs/model.md#periodic-cell-and-stress). The XDMF draws them as Polyline grids.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/scheduling/case_recording.h"
#include "orchestrator/scheduling/study_runner.h"
#include "orchestrator/study/case_file.h"

namespace triax {
namespace {

namespace fs = std::filesystem;

constexpr const char* kAuthor = "Ada Lovelace <ada@example.org>";

/// A whole dataset, any shape, converted to T; its shape in `shape`.
template <class T>
std::vector<T> read_all(hid_t file, const std::string& path, hid_t memory_type, std::vector<hsize_t>* shape = nullptr) {
  const hid_t dataset = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  EXPECT_GE(dataset, 0) << path;
  if (dataset < 0) return {};
  const hid_t space = H5Dget_space(dataset);
  std::vector<hsize_t> dims(static_cast<std::size_t>(H5Sget_simple_extent_ndims(space)));
  H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  hsize_t size = 1;
  for (hsize_t d : dims) size *= d;
  std::vector<T> values(size);
  if (size > 0) H5Dread(dataset, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
  H5Sclose(space);
  H5Dclose(dataset);
  if (shape) *shape = dims;
  return values;
}

std::string fixed_string_attribute(hid_t file, const std::string& object, const std::string& name) {
  const hid_t a = H5Aopen_by_name(file, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  const hid_t type = H5Aget_type(a);
  std::string value(H5Tget_size(type), '\0');
  H5Aread(a, type, value.data());
  H5Tclose(type);
  H5Aclose(a);
  return value.substr(0, value.find('\0'));
}

class CaseFileContents : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    folder_ = fs::temp_directory_path() / fmt::format("triax-case-contents-{}", getpid());
    fs::remove_all(folder_);
    fs::create_directories(folder_);
    // Cemented, so that bonds exist and break; a row at every step of the shear, so that each
    // snapshot has the row of its own step.
    std::ofstream(folder_ / "bonded.toml") << R"(name = "bonded"
[base]
density = "loose"
bond_strength = 20
confining_pressure_kpa = 300
[base.fidelity]
preset = "draft"
particle_count = 160
final_axial_strain = 0.02
first_compression_min_steps = 1000
first_compression_max_steps = 20000
equilibration_steps = 500
[base.protocol]
shear_record_strain = 1e-9
snapshot_strains = [0.0, 0.01, 0.02]
[matrix]
seed = [3]
)";
    setenv(kAuthorVariable, kAuthor, 1);
    StudyRunOptions run;
    run.study_path = folder_ / "bonded.toml";
    run.results_dir = folder_ / "results";
    run.threads = 1;
    const StudyRunReport report = run_study(run);
    unsetenv(kAuthorVariable);
    ASSERT_EQ(report.failed, 0);
    for (const auto& entry : fs::directory_iterator(folder_ / "results" / "cases"))
      if (entry.path().extension() == ".h5") case_file_ = entry.path();
  }
  static void TearDownTestSuite() { fs::remove_all(folder_); }

  void SetUp() override {
    ASSERT_FALSE(case_file_.empty());
    file_ = H5Fopen(case_file_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(file_, 0);
  }
  void TearDown() override {
    if (file_ >= 0) H5Fclose(file_);
  }

  static fs::path folder_, case_file_;
  hid_t file_ = -1;
};
fs::path CaseFileContents::folder_, CaseFileContents::case_file_;

TEST_F(CaseFileContents, TheAuthorIsTriaxAuthor) {
  EXPECT_EQ(fixed_string_attribute(file_, "/h5md/author", "name"), kAuthor);
}

TEST_F(CaseFileContents, EachSnapshotHoldsTheBondsAndContactsTheSeriesCountsAndTheirForcesGiveItsStress) {
  const auto snapshot_steps = read_all<std::int64_t>(file_, "/particles/all/position/step", H5T_NATIVE_INT64);
  ASSERT_EQ(snapshot_steps.size(), 3u);
  const auto row_steps = read_all<std::int64_t>(file_, "/observables/stage/step", H5T_NATIVE_INT64);
  const auto bonds_intact = read_all<double>(file_, "/observables/bonds_intact/value", H5T_NATIVE_DOUBLE);
  const auto contacts = read_all<double>(file_, "/observables/contacts/value", H5T_NATIVE_DOUBLE);
  const std::array<std::vector<double>, 3> sigma{
      read_all<double>(file_, "/observables/sigma_x/value", H5T_NATIVE_DOUBLE),
      read_all<double>(file_, "/observables/sigma_y/value", H5T_NATIVE_DOUBLE),
      read_all<double>(file_, "/observables/sigma_z/value", H5T_NATIVE_DOUBLE)};
  std::vector<hsize_t> particle_shape, bond_shape, contact_shape;
  const auto positions = read_all<double>(file_, "/particles/all/position/value", H5T_NATIVE_DOUBLE, &particle_shape);
  const auto edges = read_all<double>(file_, "/particles/all/box/edges/value", H5T_NATIVE_DOUBLE);
  const auto bond_pairs = read_all<std::int64_t>(file_, "/connectivity/bonds/value", H5T_NATIVE_INT64, &bond_shape);
  const auto bond_counts = read_all<std::int64_t>(file_, "/connectivity/bonds/count", H5T_NATIVE_INT64);
  const auto contact_pairs =
      read_all<std::int64_t>(file_, "/connectivity/contacts/value", H5T_NATIVE_INT64, &contact_shape);
  const auto contact_counts = read_all<std::int64_t>(file_, "/connectivity/contacts/count", H5T_NATIVE_INT64);
  const auto images = read_all<std::int32_t>(file_, "/connectivity/contacts/image", H5T_NATIVE_INT32);
  const auto normal = read_all<double>(file_, "/connectivity/contacts/normal_force", H5T_NATIVE_DOUBLE);
  const auto tangential = read_all<double>(file_, "/connectivity/contacts/tangential_force", H5T_NATIVE_DOUBLE);
  ASSERT_EQ(bond_shape.size(), 3u);
  ASSERT_EQ(contact_shape.size(), 3u);
  const std::size_t n = particle_shape[1], bond_width = bond_shape[1], contact_width = contact_shape[1];
  EXPECT_GT(bond_counts.front(), 0);  // cemented: bonds at the start of the shear
  for (std::size_t s = 0; s < snapshot_steps.size(); ++s) {
    const auto row = std::find(row_steps.begin(), row_steps.end(), snapshot_steps[s]) - row_steps.begin();
    ASSERT_LT(static_cast<std::size_t>(row), row_steps.size()) << "no row at the snapshot's step " << snapshot_steps[s];
    EXPECT_EQ(static_cast<double>(bond_counts[s]), bonds_intact[row]) << "snapshot " << s;
    EXPECT_EQ(static_cast<double>(contact_counts[s]), contacts[row]) << "snapshot " << s;
    // Every listed pair names two particles; the padding is −1.
    for (std::size_t k = 0; k < bond_width; ++k)
      for (int a = 0; a < 2; ++a) {
        const std::int64_t index = bond_pairs[(s * bond_width + k) * 2 + a];
        if (static_cast<std::int64_t>(k) < bond_counts[s]) {
          EXPECT_GE(index, 0);
          EXPECT_LT(index, static_cast<std::int64_t>(n));
        } else {
          EXPECT_EQ(index, -1);
        }
      }
    // σaa = −(1/V) Σ f_on_first,a l_a, l = x_second + image L − x_first (docs/model.md#periodic-cell-and-stress).
    const std::array<double, 3> cell{edges[3 * s], edges[3 * s + 1], edges[3 * s + 2]};
    EXPECT_GT(*std::min_element(cell.begin(), cell.end()), 0.0);
    std::array<double, 3> sum{};
    std::int64_t crossing = 0;
    for (std::int64_t k = 0; k < contact_counts[s]; ++k) {
      const std::size_t c = s * contact_width + static_cast<std::size_t>(k);
      const std::int64_t i = contact_pairs[2 * c], j = contact_pairs[2 * c + 1];
      bool crosses = false;
      for (std::size_t a = 0; a < 3; ++a) {
        const double xi = positions[(s * n + static_cast<std::size_t>(i)) * 3 + a];
        const double xj = positions[(s * n + static_cast<std::size_t>(j)) * 3 + a];
        const double branch = xj + images[3 * c + a] * cell[a] - xi;
        sum[a] -= (normal[3 * c + a] + tangential[3 * c + a]) * branch;
        crosses = crosses || images[3 * c + a] != 0;
      }
      crossing += crosses ? 1 : 0;
    }
    EXPECT_GT(crossing, 0) << "snapshot " << s << ": no contact across the boundary, the images are not exercised";
    const double volume = cell[0] * cell[1] * cell[2];
    for (std::size_t a = 0; a < 3; ++a)
      EXPECT_NEAR(sum[a] / volume, sigma[a][row], 1e-9 * std::abs(sigma[a][row])) << "snapshot " << s << " axis " << a;
  }
}

std::string text_of(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// The number of times `needle` occurs in `text`.
std::size_t occurrences(const std::string& text, const std::string& needle) {
  std::size_t count = 0;
  for (std::size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + needle.size())) ++count;
  return count;
}

// The image flags as the file holds them: counted since the gas, so spheres that crossed faces
// while the sample formed carry non-zero images, and the unwrapped positions position + image ·
// edges move by a small part of the cell between consecutive snapshots of the shear (a wrapped
// one would jump by L where a sphere crossed a face; the crossings themselves are tested on the
// engine, tests/engine/cell/periodic_images_test.cpp).
TEST_F(CaseFileContents, ImageFlagsMakeTheTrajectoriesBetweenSnapshotsContinuous) {
  std::vector<hsize_t> shape;
  const auto positions = read_all<double>(file_, "/particles/all/position/value", H5T_NATIVE_DOUBLE, &shape);
  std::vector<hsize_t> image_shape;
  const auto images = read_all<std::int32_t>(file_, "/particles/all/image/value", H5T_NATIVE_INT32, &image_shape);
  const auto edges = read_all<double>(file_, "/particles/all/box/edges/value", H5T_NATIVE_DOUBLE);
  ASSERT_EQ(image_shape, shape);
  ASSERT_GE(shape[0], 2u);
  const std::size_t n = shape[1];
  int crossed = 0;
  for (const std::int32_t image : images) crossed += image != 0 ? 1 : 0;
  double largest_move = 0.0;  // in units of the cell's smallest edge
  for (std::size_t k = 1; k < shape[0]; ++k)
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t a = 0; a < 3; ++a) {
        const std::size_t now = (k * n + i) * 3 + a, before = ((k - 1) * n + i) * 3 + a;
        const double unwrapped_now = positions[now] + images[now] * edges[3 * k + a];
        const double unwrapped_before = positions[before] + images[before] * edges[3 * (k - 1) + a];
        const double smallest = std::min({edges[3 * k], edges[3 * k + 1], edges[3 * k + 2]});
        largest_move = std::max(largest_move, std::abs(unwrapped_now - unwrapped_before) / smallest);
      }
  EXPECT_LT(largest_move, 0.3);
  EXPECT_GT(crossed, 0) << "no sphere crossed a face since the gas: the images show nothing";
}

TEST_F(CaseFileContents, TheXdmfDrawsTheBondsAndContactsAsPolylinesOfEachSnapshot) {
  const fs::path folder = case_file_.parent_path();
  const std::string stem = case_file_.stem().string();
  for (const char* name : {"bonds", "contacts"}) {
    const auto counts = read_all<std::int64_t>(file_, fmt::format("/connectivity/{}/count", name), H5T_NATIVE_INT64);
    const std::string document = text_of(folder / fmt::format("{}-{}.xdmf", stem, name));
    ASSERT_FALSE(document.empty()) << name;
    EXPECT_EQ(occurrences(document, "<Time Value="), counts.size()) << name;
    for (std::size_t s = 0; s < counts.size(); ++s) {
      // Snapshot s's grid: its count of segments, its row of the pairs, its row of the positions.
      const std::string grid = fmt::format("<Grid Name=\"{}_{}_step_", name, s);
      const std::size_t at = document.find(grid);
      ASSERT_NE(at, std::string::npos) << name << " " << s;
      const std::string body = document.substr(at, document.find("</Grid>", at) - at);
      EXPECT_NE(body.find(fmt::format("TopologyType=\"Polyline\" NumberOfElements=\"{}\"", counts[s])),
                std::string::npos)
          << body;
      EXPECT_NE(body.find(fmt::format(":/connectivity/{}/value|{} 0 0:1 1 1:1 {} 2:", name, s, counts[s])),
                std::string::npos)
          << body;
      EXPECT_NE(body.find(fmt::format(":/particles/all/position/value|{} 0 0:", s)), std::string::npos) << body;
      EXPECT_NE(body.find("<Attribute Name=\"image\""), std::string::npos) << body;
      if (std::string(name) == "contacts")
        EXPECT_NE(body.find("<Attribute Name=\"normal_force\""), std::string::npos) << body;
    }
  }
  // The shear's particles and cell, time = εa.
  EXPECT_NE(text_of(folder / (stem + "-strain.xdmf")).find("Polyvertex"), std::string::npos);
  EXPECT_NE(text_of(folder / (stem + "-cell.xdmf")).find("Hexahedron"), std::string::npos);
}

TEST_F(CaseFileContents, TriaxPlotDrawsTheCaseCurvesWithEveryPanel) {
  const fs::path png = folder_ / "figure" / "curves.png";
  const std::string command = fmt::format("'{}' plot '{}' --out '{}' > '{}' 2>&1", TRIAX_EXECUTABLE,
                                          case_file_.string(), png.string(), (folder_ / "plot.log").string());
  ASSERT_EQ(std::system(command.c_str()), 0) << std::ifstream(folder_ / "plot.log").rdbuf();
  std::ifstream image(png, std::ios::binary);
  char signature[8] = {};
  image.read(signature, sizeof signature);
  EXPECT_EQ(std::string(signature, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::ifstream svg_file(folder_ / "figure" / "curves.svg");
  std::stringstream svg;
  svg << svg_file.rdbuf();
  // A cemented case: all six panels, each named in the SVG.
  for (const char* panel : {"q", "ratio", "ev", "e", "bonds", "contacts"})
    EXPECT_NE(svg.str().find(fmt::format("id=\"panel-{}\"", panel)), std::string::npos) << panel;
  EXPECT_NE(svg.str().find("axial strain εa (%)"), std::string::npos);
  // A study option is refused for a case file.
  EXPECT_NE(
      std::system(
          fmt::format("'{}' plot '{}' --study x > /dev/null 2>&1", TRIAX_EXECUTABLE, case_file_.string()).c_str()),
      0);
}

/// A case file of the fixture's case that starts from `packing`, with `extra` lines in its [protocol].
std::string case_from_packing(const std::string& packing, const std::string& extra = {},
                              const std::string& extra_fidelity = {}) {
  return fmt::format(R"(density = "loose"
bond_strength = 20
confining_pressure_kpa = 300
packing_file = "{}"
[fidelity]
preset = "draft"
final_axial_strain = 0.02
first_compression_min_steps = 1000
first_compression_max_steps = 20000
equilibration_steps = 500
{}
[protocol]
shear_record_strain = 1e-4
{}
)",
                     packing, extra_fidelity, extra);
}

TEST_F(CaseFileContents, ACaseStartsFromAnExportedPreparedSampleInTheSamePreparedState) {
  fs::path prepared;
  for (const auto& entry : fs::directory_iterator(folder_ / "results" / "preparations"))
    if (entry.path().extension() == ".prepared") prepared = entry.path();
  ASSERT_FALSE(prepared.empty());
  for (const char* format : {"csv", "data"}) {
    const fs::path exported = folder_ / fmt::format("sample.{}", format);
    ASSERT_EQ(std::system(fmt::format("'{}' export '{}' --out '{}' > /dev/null", TRIAX_EXECUTABLE, prepared.string(),
                                      exported.string())
                              .c_str()),
              0);
    // Relative to the case file's folder.
    const CaseDescription d =
        parse_case_toml(case_from_packing(exported.filename().string()), (folder_ / "from-packing.toml").string());
    EXPECT_EQ(d.packing_file, exported.string());
    EXPECT_EQ(d.fidelity.particle_count, 160);
    RunOptions run;
    run.prepared_sample_path = folder_ / fmt::format("from-{}.prepared", format);
    run.stop_after_preparation = true;
    const CaseSummary summary = run_triaxial_test(d, run);
    // The prepared state the fixture's case recorded: its void ratio and contacts (the bonds it made).
    const auto parameter = [&](const char* name) {
      double value = 0.0;
      const hid_t a = H5Aopen_by_name(file_, "/parameters", name, H5P_DEFAULT, H5P_DEFAULT);
      H5Aread(a, H5T_NATIVE_DOUBLE, &value);
      H5Aclose(a);
      return value;
    };
    EXPECT_NEAR(summary.preparation.void_ratio, parameter("preparation.void_ratio"), 1e-12) << format;
    EXPECT_EQ(static_cast<double>(summary.preparation.contacts), parameter("preparation.contacts")) << format;
    EXPECT_EQ(summary.preparation.steps, 0) << format;
    EXPECT_TRUE(fs::exists(run.prepared_sample_path)) << format;
    // The same bytes give the same key wherever the file is; other bytes another.
    fs::copy_file(exported, folder_ / "results" / exported.filename(), fs::copy_options::overwrite_existing);
    const CaseDescription moved =
        parse_case_toml(case_from_packing(exported.filename().string()), (folder_ / "results" / "moved.toml").string());
    EXPECT_EQ(preparation_key(moved), preparation_key(d));
    EXPECT_NE(preparation_key(d).size(), 0u);
    // A file changed after the case was read is refused when the run starts.
    std::ofstream(exported, std::ios::app) << "\n";
    RunOptions again;
    again.stop_after_preparation = true;
    try {
      (void)run_triaxial_test(d, again);
      ADD_FAILURE() << format << ": a changed packing_file was run";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("changed since the case was read"), std::string::npos) << e.what();
    }
    EXPECT_NE(parse_case_toml(case_from_packing(exported.filename().string()), (folder_ / "again.toml").string())
                  .packing_sha256,
              d.packing_sha256);
  }
}

TEST_F(CaseFileContents, APackingFileIsCheckedBeforeAnythingRuns) {
  const auto error_of = [&](const std::string& text) {
    try {
      (void)parse_case_toml(text, (folder_ / "bad.toml").string());
    } catch (const CaseFileError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(error_of(case_from_packing("absent.csv")).find("packing_file = \"absent.csv\": no such file"),
            std::string::npos)
      << error_of(case_from_packing("absent.csv"));
  std::ofstream(folder_ / "no-cell.csv") << "x,y,z,radius\n0.001,0.001,0.001,0.0001\n";
  EXPECT_NE(error_of(case_from_packing("no-cell.csv")).find("no cell edges"), std::string::npos);
  std::ofstream(folder_ / "big.csv") << "# cell 0.01 0.01 0.01\nx,y,z,radius\n0.001,0.001,0.001,0.001\n";
  EXPECT_NE(error_of(case_from_packing("big.csv")).find("outside the PSD's"), std::string::npos)
      << error_of(case_from_packing("big.csv"));
  std::ofstream(folder_ / "one.csv") << "# cell 0.01 0.01 0.01\nx,y,z,radius\n0.001,0.001,0.001,0.0001\n";
  EXPECT_NE(error_of(case_from_packing("one.csv", "targets = \"paper\"")).find("not prepared to a target"),
            std::string::npos);
  const std::string count = error_of(case_from_packing("one.csv", {}, "particle_count = 160"));
  EXPECT_NE(count.find("fidelity.particle_count = 160: is 160 but packing_file"), std::string::npos) << count;
  EXPECT_NE(count.find("holds 1 spheres"), std::string::npos) << count;
}

TEST(CaseAuthor, FromTheEnvironmentChecked) {
  unsetenv(kAuthorVariable);
  EXPECT_EQ(case_author(), "unknown");
  setenv(kAuthorVariable, "Grace Hopper", 1);
  EXPECT_EQ(case_author(), "Grace Hopper");
  for (const std::string bad : {std::string("  "), std::string("two\nlines"), std::string(201, 'a')}) {
    setenv(kAuthorVariable, bad.c_str(), 1);
    try {
      (void)case_author();
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("TRIAX_AUTHOR"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("1 to 200 bytes"), std::string::npos) << e.what();
    }
  }
  unsetenv(kAuthorVariable);
}

}  // namespace
}  // namespace triax
