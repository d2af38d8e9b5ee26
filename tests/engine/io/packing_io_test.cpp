// Packing files: bit-exact round trips, the shared reference scene in both formats and against the
// figures of its README (produced by another code), and error messages that name file and line.
#include "engine/io/packing_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/observables/observables.h"
#include "tests/engine/scenes.h"

namespace triax {
namespace {

const std::filesystem::path kReferenceCsv = TRIAX_SOURCE_DIR "/bench/jammed-5206.csv";
const std::filesystem::path kReferenceData = TRIAX_SOURCE_DIR "/bench/jammed-5206.data";

/// A file in the test temporary directory, removed when the test ends.
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& name)
      : path_(std::filesystem::path(::testing::TempDir()) /
              ("triax_packing_io_" + std::to_string(::getpid()) + "_" + name)) {}
  ScratchFile(const std::string& name, const std::string& text) : ScratchFile(name) { std::ofstream(path_) << text; }
  ~ScratchFile() { std::filesystem::remove(path_); }
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void expect_same_bits(const Packing& a, const Packing& b) {
  EXPECT_EQ(std::memcmp(&a.cell_edges, &b.cell_edges, sizeof(Vec3)), 0);
  EXPECT_TRUE(same_bits(a.positions, b.positions));
  EXPECT_TRUE(same_bits(a.radii, b.radii));
  EXPECT_TRUE(same_bits(a.velocities, b.velocities));
}

/// Awkward values on purpose: %.17g must carry every bit of them.
Packing awkward_packing(bool with_velocities) {
  Packing packing = test::random_packing(test::psd_radii(100), 0.3, 51, true);
  packing.cell_edges.y *= 1.0 + 1e-15;
  packing.radii[3] = 1.0 / 3.0 * 1e-4;
  packing.positions[5] = {1e-300 + 0.0, 0.1 + 0.2, std::nextafter(packing.cell_edges.z, 0.0)};
  if (with_velocities) {
    test::add_random_velocities(packing, 2.605e15, 1e-7, 52);
    packing.velocities[0] = {-0.0, 1e-300, -1.2345678901234567e-12};
  }
  return packing;
}

TEST(PackingIo, CsvRoundTripIsBitExact) {
  for (bool with_velocities : {false, true}) {
    const Packing original = awkward_packing(with_velocities);
    const ScratchFile file(with_velocities ? "round_trip_v.csv" : "round_trip.csv");
    write_packing_csv(original, file.path());
    const Packing read = read_packing(file.path());
    SCOPED_TRACE(with_velocities ? "with velocities" : "without velocities");
    expect_same_bits(original, read);
  }
}

TEST(PackingIo, LammpsRoundTripIsBitExact) {
  for (bool with_velocities : {false, true}) {
    const Packing original = awkward_packing(with_velocities);
    const ScratchFile file(with_velocities ? "round_trip_v.data" : "round_trip.data");
    write_packing_lammps(original, 2.605e15, file.path());
    const Packing read = read_packing(file.path());
    SCOPED_TRACE(with_velocities ? "with velocities" : "without velocities");
    expect_same_bits(original, read);
  }
}

// %.17g writes subnormal numbers too (a velocity damped towards zero can become one); reading
// must give them back. Fails while the readers parse with std::stod, which throws out_of_range
// for them.
TEST(PackingIo, RoundTripKeepsSubnormalNumbers) {
  Packing original = awkward_packing(true);
  original.velocities[1] = {std::numeric_limits<double>::denorm_min(), -1e-310, 0.0};
  const ScratchFile csv("subnormal.csv"), data("subnormal.data");
  write_packing_csv(original, csv.path());
  write_packing_lammps(original, 2.605e15, data.path());
  for (const auto& path : {csv.path(), data.path()}) {
    SCOPED_TRACE(path.string());
    try {
      expect_same_bits(original, read_packing(path));
    } catch (const PackingFileError& e) {
      ADD_FAILURE() << e.what();
    }
  }
}

// The two files of the reference scene hold one packing; the LAMMPS atoms are in another order.
TEST(PackingIo, ReferenceSceneCsvAndLammpsHoldTheSamePacking) {
  const Packing csv = read_packing(kReferenceCsv);
  const Packing data = read_packing(kReferenceData);
  ASSERT_EQ(csv.size(), 5206u);
  ASSERT_EQ(data.size(), 5206u);
  EXPECT_EQ(csv.cell_edges, data.cell_edges);
  EXPECT_EQ(csv.cell_edges, (Vec3{0.003995, 0.003995, 0.003995}));
  using Sphere = std::tuple<double, double, double, double>;
  auto sorted = [](const Packing& p) {
    std::vector<Sphere> out;
    for (std::size_t i = 0; i < p.size(); ++i)
      out.emplace_back(p.positions[i].x, p.positions[i].y, p.positions[i].z, p.radii[i]);
    std::sort(out.begin(), out.end());
    return out;
  };
  const auto a = sorted(csv), b = sorted(data);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(std::get<0>(a[i]), std::get<0>(b[i]), 1e-15) << "sphere " << i;
    EXPECT_NEAR(std::get<1>(a[i]), std::get<1>(b[i]), 1e-15) << "sphere " << i;
    EXPECT_NEAR(std::get<2>(a[i]), std::get<2>(b[i]), 1e-15) << "sphere " << i;
    EXPECT_EQ(std::get<3>(a[i]), std::get<3>(b[i])) << "sphere " << i;
  }
  // The PSD of docs/model.md#particles-and-material, exactly.
  for (const auto& [diameter, count] : test::kReferencePsd)
    EXPECT_EQ(std::count(csv.radii.begin(), csv.radii.end(), 0.5 * diameter), count) << "diameter " << diameter;
}

/// What `triax inspect` computes: Hertz forces from the overlaps, no history, no friction.
Observables inspect(const Packing& packing) {
  const Material material;
  const SimulationConfig config{1.0, 1e-3 * min_radius(packing), 2, true};
  const Simulation<HertzMindlin> scene(packing, material, HertzMindlin{HertzMindlin::Params::from(material, 0.0, 0.0)},
                                       config);
  return observe(scene, material);
}

TEST(PackingIo, ReferenceSceneBothFormatsGiveTheSameObservables) {
  const Observables csv = inspect(read_packing(kReferenceCsv));
  const Observables data = inspect(read_packing(kReferenceData));
  EXPECT_EQ(csv.contacts, data.contacts);
  EXPECT_NEAR(csv.void_ratio, data.void_ratio, 1e-12);
  EXPECT_NEAR(csv.mean_stress / data.mean_stress, 1.0, 1e-9);
}

// Figures of shared/bench/README.md, computed by another code on the same packing.
TEST(PackingIo, ReferenceSceneMatchesItsReadme) {
  const Observables o = inspect(read_packing(kReferenceCsv));
  EXPECT_NEAR(static_cast<double>(o.contacts), 7726.0, 0.01 * 7726.0);
  EXPECT_NEAR(o.void_ratio, 0.84, 0.005);
  EXPECT_NEAR(o.coordination, 2.97, 0.01 * 2.97);
  EXPECT_NEAR(o.mechanical_coordination, 4.03, 0.01 * 4.03);
  EXPECT_NEAR(o.mean_stress, 1.55e6, 0.01 * 1.55e6);
  // Void ratio has a closed form from the files' content alone.
  const Packing packing = read_packing(kReferenceCsv);
  EXPECT_NEAR(o.void_ratio, std::pow(0.003995, 3) / solid_volume(packing) - 1.0, 1e-12);
}

#ifdef TRIAX_EXECUTABLE
/// The number after `"key": ` in a flat JSON object.
double json_number(const std::string& json, const std::string& key) {
  const auto at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) {
    ADD_FAILURE() << "no " << key << " in " << json;
    return 0.0;
  }
  return std::stod(json.substr(at + key.size() + 4));
}

// The same figures through the command line, `triax inspect --json`.
TEST(PackingIo, InspectCommandMatchesReadmeOfReferenceScene) {
  const std::string command = std::string(TRIAX_EXECUTABLE) + " inspect '" + kReferenceData.string() + "' --json";
  std::FILE* pipe = ::popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string json;
  char buffer[4096];
  while (std::size_t got = std::fread(buffer, 1, sizeof buffer, pipe)) json.append(buffer, got);
  ASSERT_EQ(::pclose(pipe), 0) << command << "\n" << json;
  EXPECT_EQ(json_number(json, "particles"), 5206.0);
  EXPECT_NEAR(json_number(json, "contacts"), 7726.0, 0.01 * 7726.0);
  EXPECT_NEAR(json_number(json, "void_ratio"), 0.84, 0.005);
  EXPECT_NEAR(json_number(json, "coordination"), 2.97, 0.01 * 2.97);
  EXPECT_NEAR(json_number(json, "mechanical_coordination"), 4.03, 0.01 * 4.03);
  EXPECT_NEAR(json_number(json, "mean_stress_pa"), 1.55e6, 0.01 * 1.55e6);
}
#endif

/// The message of the PackingFileError thrown while reading `text` as `name`.
std::string read_error(const std::string& name, const std::string& text) {
  const ScratchFile file(name, text);
  try {
    (void)read_packing(file.path());
  } catch (const PackingFileError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a PackingFileError: " << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no error reading " << name;
  return {};
}

std::string scratch_path(const std::string& name) { return ScratchFile(name).path().string(); }

TEST(PackingIo, CsvErrorsNameFileAndLine) {
  const std::string no_cell = read_error("no_cell.csv", "x,y,z,radius\n1e-4,2e-4,3e-4,1e-4\n");
  EXPECT_NE(no_cell.find(scratch_path("no_cell.csv")), std::string::npos) << no_cell;
  EXPECT_NE(no_cell.find("cell"), std::string::npos) << no_cell;

  const std::string bad_number =
      read_error("bad_number.csv", "# cell 1e-3 1e-3 1e-3\nx,y,z,radius\n1e-4,2e-4,3e-4,1e-4\n1e-4,2x-4,3e-4,1e-4\n");
  EXPECT_NE(bad_number.find(scratch_path("bad_number.csv") + ":4"), std::string::npos) << bad_number;
  EXPECT_NE(bad_number.find("2x-4"), std::string::npos) << bad_number;

  const std::string bad_header = read_error("bad_header.csv", "# cell 1e-3 1e-3 1e-3\n\nx,y,r\n");
  EXPECT_NE(bad_header.find(scratch_path("bad_header.csv") + ":3"), std::string::npos) << bad_header;

  const std::string short_row = read_error("short_row.csv", "# cell 1e-3 1e-3 1e-3\nx,y,z,radius\n1e-4,2e-4\n");
  EXPECT_NE(short_row.find(scratch_path("short_row.csv") + ":3"), std::string::npos) << short_row;

  const std::string bad_radius =
      read_error("bad_radius.csv", "# cell 1e-3 1e-3 1e-3\nx,y,z,radius\n1e-4,2e-4,3e-4,0\n");
  EXPECT_NE(bad_radius.find(scratch_path("bad_radius.csv")), std::string::npos) << bad_radius;
}

TEST(PackingIo, CoincidentCentresAndNonFiniteNumbersAreRefused) {
  // Two spheres at one centre have no contact direction: every stress of theirs would be NaN.
  const std::string same = read_error("same_centre.csv",
                                      "# cell 1e-3 1e-3 1e-3\nx,y,z,radius\n1e-4,2e-4,3e-4,1e-4\n5e-4,5e-4,5e-4,1e-4\n"
                                      "1e-4,2e-4,3e-4,2e-4\n");
  EXPECT_NE(same.find("particles 1 and 3 have the same centre"), std::string::npos) << same;
  // The same centre through the periodic cell: x = 1e-4 + Lx.
  const std::string image = read_error(
      "image_centre.csv", "# cell 1e-3 1e-3 1e-3\nx,y,z,radius\n0.25e-3,2.5e-4,5e-4,1e-4\n1.25e-3,2.5e-4,5e-4,1e-4\n");
  EXPECT_NE(image.find("particles 1 and 2 have the same centre"), std::string::npos) << image;
  EXPECT_NE(image.find("modulo the periodic cell"), std::string::npos) << image;
  const std::string infinite = read_error("inf.csv", "# cell 1e-3 1e-3 1e-3\nx,y,z,radius\ninf,2e-4,3e-4,1e-4\n");
  EXPECT_NE(infinite.find("coordinates must be finite"), std::string::npos) << infinite;
  const std::string huge_cell = read_error("inf_cell.csv", "# cell inf 1e-3 1e-3\nx,y,z,radius\n1e-4,2e-4,3e-4,1e-4\n");
  EXPECT_NE(huge_cell.find("positive and finite"), std::string::npos) << huge_cell;
}

std::string lammps_file(const std::string& atoms_line, const std::string& box_z, const std::string& second_atom) {
  return "LAMMPS data file\n\n" + atoms_line + "\n1 atom types\n\n0 1e-3 xlo xhi\n0 1e-3 ylo yhi\n" + box_z +
         "\n\nAtoms # sphere\n\n1 1 2e-4 2605 1e-4 2e-4 3e-4 0 0 0\n" + second_atom + "\n";
}

TEST(PackingIo, LammpsErrorsNameFileAndLine) {
  const std::string good_z = "0 1e-3 zlo zhi", good_atom = "2 1 2e-4 2605 5e-4 6e-4 7e-4 0 0 0";
  {  // the file itself is fine: the errors below come from the one defect each
    const ScratchFile file("good.data", lammps_file("2 atoms", good_z, good_atom));
    const Packing p = read_packing(file.path());
    ASSERT_EQ(p.size(), 2u);
    EXPECT_EQ(p.positions[1], (Vec3{5e-4, 6e-4, 7e-4}));
  }
  // Line 13 is the second atom.
  const std::string short_atom =
      read_error("short_atom.data", lammps_file("2 atoms", good_z, "2 1 2e-4 2605 5e-4 6e-4"));
  EXPECT_NE(short_atom.find(scratch_path("short_atom.data") + ":13"), std::string::npos) << short_atom;

  const std::string missing_box = read_error("missing_box.data", lammps_file("2 atoms", "", good_atom));
  EXPECT_NE(missing_box.find(scratch_path("missing_box.data")), std::string::npos) << missing_box;

  const std::string too_few = read_error("too_few.data", lammps_file("3 atoms", good_z, good_atom));
  EXPECT_NE(too_few.find(scratch_path("too_few.data")), std::string::npos) << too_few;
}

// A malformed number must be an error, not skipped: skipping shifts the columns after it (here the
// image flags would become z). Fails while the LAMMPS reader drops unparsable tokens.
TEST(PackingIo, LammpsBadNumberInAtomLineIsAnErrorNamingFileAndLine) {
  const std::string message = read_error(
      "bad_atom_number.data", lammps_file("2 atoms", "0 1e-3 zlo zhi", "2 1 2e-4 2605 5e-4 6x-4 7e-4 0 0 0"));
  EXPECT_NE(message.find(scratch_path("bad_atom_number.data") + ":13"), std::string::npos) << message;
}

// Fails while the atom count is parsed with std::stoll, whose exception names neither.
TEST(PackingIo, LammpsBadAtomCountIsAnErrorNamingFileAndLine) {
  const std::string message =
      read_error("bad_count.data", lammps_file("two atoms", "0 1e-3 zlo zhi", "2 1 2e-4 2605 5e-4 6e-4 7e-4 0 0 0"));
  EXPECT_NE(message.find(scratch_path("bad_count.data") + ":3"), std::string::npos) << message;
}

TEST(PackingIo, MissingFileIsNamed) {
  const std::string missing = scratch_path("does_not_exist.csv");
  try {
    (void)read_packing(missing);
    ADD_FAILURE() << "no error";
  } catch (const PackingFileError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace triax
