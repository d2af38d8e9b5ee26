// `triax export` of a real prepared sample and of a case's snapshot, read back by the project's
// packing reader and by LAMMPS itself (read_data): the same spheres, the same cell. LAMMPS is
// Debian's `lammps` (scripts/packages.txt); under CI=true its absence is a failure, not a skip.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include "engine/io/packing_io.h"
#include "orchestrator/scheduling/study_runner.h"

namespace triax {
namespace {

namespace fs = std::filesystem;

std::string output_of(const std::string& command) {
  std::string out;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return out;
  char buffer[4096];
  while (fgets(buffer, sizeof buffer, pipe)) out += buffer;
  pclose(pipe);
  return out;
}

bool lammps_available() { return std::system("command -v lmp >/dev/null 2>&1") == 0; }

class Export : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    folder_ = fs::temp_directory_path() / fmt::format("triax-export-{}", getpid());
    fs::remove_all(folder_);
    fs::create_directories(folder_);
    std::ofstream(folder_ / "one.toml") << R"(name = "one"
[base]
density = "loose"
bond_strength = 0
confining_pressure_kpa = 100
[base.fidelity]
preset = "draft"
particle_count = 160
final_axial_strain = 0.05
first_compression_min_steps = 1000
first_compression_max_steps = 20000
equilibration_steps = 500
[base.protocol]
shear_record_strain = 0.0005
snapshot_strains = [0.0, 0.05]
[matrix]
seed = [4]
)";
    StudyRunOptions run;
    run.study_path = folder_ / "one.toml";
    run.results_dir = folder_ / "results";
    run.threads = 1;
    ASSERT_EQ(run_study(run).failed, 0);
  }
  static void TearDownTestSuite() { fs::remove_all(folder_); }

  static fs::path only(const fs::path& dir, const std::string& extension) {
    for (const auto& entry : fs::directory_iterator(dir))
      if (entry.path().extension() == extension) return entry.path();
    return {};
  }
  static std::string triax() { return TRIAX_EXECUTABLE; }
  static fs::path folder_;
};
fs::path Export::folder_;

TEST_F(Export, PreparedSampleReadsBackAsTheSameSpheresInEveryFormat) {
  const fs::path prepared = only(folder_ / "results" / "preparations", ".prepared");
  ASSERT_FALSE(prepared.empty());
  for (const char* name : {"sample.csv", "sample.data", "sample.vtk"})
    ASSERT_NE(output_of(fmt::format("{} export '{}' --out '{}'", triax(), prepared.string(), (folder_ / name).string()))
                  .find("160 spheres"),
              std::string::npos)
        << name;
  const Packing csv = read_packing(folder_ / "sample.csv");
  const Packing lammps = read_packing(folder_ / "sample.data");
  ASSERT_EQ(csv.size(), 160u);
  ASSERT_EQ(lammps.size(), 160u);
  EXPECT_EQ(csv.cell_edges.x, lammps.cell_edges.x);
  EXPECT_EQ(csv.cell_edges.z, lammps.cell_edges.z);
  for (std::size_t i = 0; i < csv.size(); ++i) {
    EXPECT_EQ(csv.positions[i].x, lammps.positions[i].x) << i;
    EXPECT_EQ(csv.radii[i], lammps.radii[i]) << i;
    // Wrapped into the cell [0, L) on every axis.
    EXPECT_GE(csv.positions[i].y, 0.0);
    EXPECT_LT(csv.positions[i].y, csv.cell_edges.y);
  }
  std::ifstream vtk(folder_ / "sample.vtk");
  std::string text((std::istreambuf_iterator<char>(vtk)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.rfind("# vtk DataFile Version 3.0\n", 0), 0u);
  EXPECT_NE(text.find("POINTS 160 double\n"), std::string::npos);
  EXPECT_NE(text.find("VERTICES 160 320\n"), std::string::npos);
  EXPECT_NE(text.find("SCALARS radius double 1\n"), std::string::npos);
}

TEST_F(Export, SnapshotIsReadByLammps) {
  if (!lammps_available()) {
    if (std::getenv("CI") != nullptr && std::string(std::getenv("CI")) == "true")
      FAIL() << "lmp (Debian package lammps, scripts/packages.txt) is not installed on CI";
    GTEST_SKIP() << "lmp is not installed (Debian package lammps)";
  }
  const fs::path h5 = only(folder_ / "results" / "cases", ".h5");
  ASSERT_FALSE(h5.empty());
  const fs::path data = folder_ / "last.data";
  ASSERT_NE(
      output_of(fmt::format("{} export '{}' --out '{}'", triax(), h5.string(), data.string())).find("160 spheres"),
      std::string::npos);
  const Packing ours = read_packing(data);
  const fs::path script = folder_ / "in.read";
  std::ofstream(script) << fmt::format(
      "atom_style sphere\nboundary p p p\nread_data {}\n"
      "variable n equal atoms\nvariable v equal vol\n"
      "print \"ATOMS ${{n}} VOLUME ${{v}}\"\n",
      data.string());
  const std::string out =
      output_of(fmt::format("cd '{}' && lmp -in '{}' -log none", folder_.string(), script.string()));
  std::smatch found;
  ASSERT_TRUE(std::regex_search(out, found, std::regex("ATOMS ([0-9]+) VOLUME ([0-9.eE+-]+)"))) << out;
  EXPECT_EQ(std::stoi(found[1]), 160);
  const double volume = ours.cell_edges.x * ours.cell_edges.y * ours.cell_edges.z;
  EXPECT_NEAR(std::stod(found[2]), volume, 1e-6 * volume);
  // A snapshot the file does not have is refused with the range it has (2 snapshots: 0 and 1).
  const std::string refused =
      output_of(fmt::format("{} export '{}' --snapshot 5 --out '{}'", triax(), h5.string(), data.string()));
  EXPECT_NE(refused.find("has snapshots 0 to 1"), std::string::npos) << refused;
}

}  // namespace
}  // namespace triax
