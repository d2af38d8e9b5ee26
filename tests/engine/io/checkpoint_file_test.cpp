// Checkpoint files: every record type round-trips, corruption and truncation are refused with the
// file named, a commit is atomic (also under SIGKILL), and a scene restored from a checkpoint
// continues with the same bits as the scene that never stopped.
#include "engine/io/checkpoint_file.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/contact/hertz_mindlin.h"
#include "engine/dynamics/simulation.h"
#include "engine/io/checkpoint_state.h"
#include "engine/neighbour/verlet_list.h"

namespace triax {
namespace {

namespace fs = std::filesystem;

/// This process's scratch folder, removed when the test program exits.
const fs::path& scratch_directory() {
  struct Folder {
    fs::path path = fs::path(::testing::TempDir()) / ("checkpoint_test_" + std::to_string(::getpid()));
    Folder() { fs::create_directories(path); }
    ~Folder() {
      std::error_code ignored;
      fs::remove_all(path, ignored);
    }
  };
  static const Folder folder;
  return folder.path;
}

fs::path scratch(const std::string& name) { return scratch_directory() / name; }

std::vector<char> slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void spit(const fs::path& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

/// The message of the CheckpointError that reading `path` throws (empty if it reads).
std::string read_error(const fs::path& path) {
  try {
    CheckpointReader reader(path);
  } catch (const CheckpointError& error) {
    return error.what();
  }
  return {};
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}
template <class T>
bool same_bits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

TEST(Checkpoint, Crc32MatchesTheStandardCheckValue) {
  // The check value of CRC-32/ISO-HDLC (zlib's crc32) for "123456789".
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32("", 0), 0u);
  // Incremental use gives the same as one pass.
  EXPECT_EQ(crc32("6789", 4, crc32("12345", 5)), 0xCBF43926u);
}

TEST(Checkpoint, EveryRecordTypeRoundTrips) {
  const fs::path path = scratch("types.ckp");
  const std::vector<double> doubles{1.0, -0.0, 1e-300, std::numeric_limits<double>::quiet_NaN(), 3.25};
  const std::vector<Vec3> vectors{{1, 2, 3}, {-4e-9, 5e9, 6}};
  const std::vector<ImageShift> shifts{{1, -1, 0}, {0, 0, 1}};
  const std::vector<std::uint32_t> indices{7, 0, 4294967295u};
  const std::vector<std::int64_t> empty;
  const unsigned char raw[] = {0x00, 0xFF, 0x7F, 0x80};
  const std::string text("σc = 300 kPa\0with a NUL", 23);
  {
    CheckpointWriter writer;
    writer.put("doubles", doubles);
    writer.put("vectors", vectors);
    writer.put("shifts", shifts);
    writer.put("indices", indices);
    writer.put("empty", empty);
    writer.put_bytes("raw", raw, sizeof(raw));
    writer.put_value("step", std::int64_t{123456789012345});
    writer.put_value("edges", Vec3{1e-3, 2e-3, 3e-3});
    writer.put_string("text", text);
    writer.put_string("no text", "");
    EXPECT_THROW(writer.put_value("step", 1), std::invalid_argument);  // names are unique
    writer.commit(path);
  }
  const CheckpointReader reader(path);
  EXPECT_TRUE(same_bits(reader.get<double>("doubles"), doubles));  // NaN and −0 bit for bit
  EXPECT_TRUE(same_bits(reader.get<Vec3>("vectors"), vectors));
  EXPECT_EQ(reader.get<ImageShift>("shifts"), shifts);
  EXPECT_EQ(reader.get<std::uint32_t>("indices"), indices);
  EXPECT_TRUE(reader.get<std::int64_t>("empty").empty());
  const std::vector<unsigned char> raw_back = reader.get<unsigned char>("raw");
  EXPECT_EQ(raw_back, std::vector<unsigned char>(raw, raw + sizeof(raw)));
  EXPECT_EQ(reader.get_value<std::int64_t>("step"), 123456789012345);
  EXPECT_EQ(reader.get_value<Vec3>("edges"), (Vec3{1e-3, 2e-3, 3e-3}));
  EXPECT_EQ(reader.get_string("text"), text);
  EXPECT_EQ(reader.get_string("no text"), "");
  EXPECT_TRUE(reader.has("raw"));
  EXPECT_FALSE(reader.has("missing"));
  EXPECT_EQ(reader.names().size(), 10u);
}

TEST(Checkpoint, WrongTypeOrMissingRecordIsNamed) {
  const fs::path path = scratch("typed.ckp");
  CheckpointWriter writer;
  writer.put("radius", std::vector<double>{1.0, 2.0});
  writer.commit(path);
  const CheckpointReader reader(path);
  try {
    (void)reader.get<float>("radius");
    FAIL() << "read doubles as floats";
  } catch (const CheckpointError& error) {
    const std::string text = error.what();
    EXPECT_NE(text.find(path.string()), std::string::npos) << text;
    EXPECT_NE(text.find("\"radius\" holds elements of 8 bytes, read as 4"), std::string::npos) << text;
  }
  EXPECT_THROW((void)reader.get_value<double>("radius"), CheckpointError);  // two elements, not one
  try {
    (void)reader.get<double>("mass");
    FAIL() << "read a missing record";
  } catch (const CheckpointError& error) {
    EXPECT_NE(std::string(error.what()).find("no record \"mass\""), std::string::npos) << error.what();
  }
}

std::vector<char> sample_checkpoint(const fs::path& path) {
  CheckpointWriter writer;
  writer.put("values", std::vector<double>(8, 1.5));
  writer.put_string("label", "sample");
  writer.commit(path);
  return slurp(path);
}

TEST(Checkpoint, AnyFlippedByteIsDetected) {
  const fs::path path = scratch("flipped.ckp");
  const std::vector<char> good = sample_checkpoint(path);
  for (std::size_t at = 0; at < good.size(); ++at) {
    std::vector<char> bad = good;
    bad[at] = static_cast<char>(bad[at] ^ 0x10);
    spit(path, bad);
    const std::string error = read_error(path);
    ASSERT_FALSE(error.empty()) << "flipped byte " << at << " of " << good.size() << " went unnoticed";
    EXPECT_NE(error.find(path.string()), std::string::npos) << error;
  }
  std::vector<char> bad = good;
  bad[good.size() / 2] ^= 0x01;
  spit(path, bad);
  EXPECT_NE(read_error(path).find("CRC-32"), std::string::npos) << read_error(path);
  bad = good;
  bad[8] = 2;  // format version
  spit(path, bad);
  EXPECT_NE(read_error(path).find("format version 2"), std::string::npos) << read_error(path);
  bad = good;
  bad[0] = 'X';
  spit(path, bad);
  EXPECT_NE(read_error(path).find("not a Triax checkpoint"), std::string::npos) << read_error(path);
}

TEST(Checkpoint, TruncatedFileIsRejectedClearly) {
  const fs::path path = scratch("truncated.ckp");
  const std::vector<char> good = sample_checkpoint(path);
  for (std::size_t size = 1; size < good.size(); size += 3) {
    spit(path, std::vector<char>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(size)));
    const std::string error = read_error(path);
    EXPECT_NE(error.find(path.string()), std::string::npos) << size << ": " << error;
    EXPECT_NE(error.find("truncated"), std::string::npos) << size << ": " << error;
  }
  spit(path, {});
  EXPECT_FALSE(read_error(path).empty());
  EXPECT_NE(read_error(scratch("never-written.ckp")).find("cannot open"), std::string::npos);
}

TEST(Checkpoint, CommitIsAtomic) {
  const fs::path path = scratch("atomic.ckp");
  const fs::path temporary = path.string() + ".tmp";
  CheckpointWriter old_writer;
  old_writer.put_string("generation", "old");
  old_writer.commit(path);
  EXPECT_FALSE(fs::exists(temporary)) << "the temporary file outlived the commit";

  // A writer that throws before its commit leaves the old checkpoint as it was.
  try {
    CheckpointWriter writer;
    writer.put_string("generation", "new");
    throw std::runtime_error("the stage failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(CheckpointReader(path).get_string("generation"), "old");

  // A commit that cannot write leaves nothing behind and says where.
  const fs::path unwritable = scratch("no-such-directory") / "x.ckp";
  try {
    old_writer.commit(unwritable);
    FAIL() << "committed into a missing directory";
  } catch (const CheckpointError& error) {
    EXPECT_NE(std::string(error.what()).find(unwritable.string()), std::string::npos) << error.what();
  }
  EXPECT_FALSE(fs::exists(unwritable.string() + ".tmp"));

  CheckpointWriter new_writer;
  new_writer.put_string("generation", "new");
  new_writer.commit(path);
  EXPECT_EQ(CheckpointReader(path).get_string("generation"), "new");
  EXPECT_FALSE(fs::exists(temporary));
}

TEST(Checkpoint, KillDuringCommitsLeavesAWholeCheckpoint) {
  const fs::path path = scratch("killed.ckp");
  constexpr std::size_t kValues = 1 << 18;  // 2 MiB per checkpoint: a kill lands mid-write often
  const auto write_generation = [&](std::int64_t generation) {
    CheckpointWriter writer;
    writer.put_value("generation", generation);
    writer.put("payload", std::vector<std::int64_t>(kValues, generation));
    writer.commit(path);
  };
  write_generation(0);
  std::mt19937 rng(7);
  for (int attempt = 0; attempt < 6; ++attempt) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (std::int64_t generation = 1;; ++generation) write_generation(generation);
    }
    std::this_thread::sleep_for(std::chrono::microseconds(2000 + rng() % 20000));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    const CheckpointReader reader(path);  // throws on a torn file
    const auto generation = reader.get_value<std::int64_t>("generation");
    EXPECT_EQ(reader.get<std::int64_t>("payload"), std::vector<std::int64_t>(kValues, generation));
  }
}

// ---- a scene saved and restored ---------------------------------------------------------------

constexpr double kSpacing = 0.2e-3;  // lattice spacing, m

/// 5 × 5 × 8 spheres on a jittered cubic lattice, slightly larger than the spacing so that most
/// neighbours overlap by ~1e-6 m, in a periodic cuboid.
Packing jittered_lattice() {
  Packing packing;
  constexpr int nx = 5, ny = 5, nz = 8;
  packing.cell_edges = {nx * kSpacing, ny * kSpacing, nz * kSpacing};
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> jitter(-0.01 * kSpacing, 0.01 * kSpacing);
  std::uniform_real_distribution<double> size(0.500, 0.506);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        packing.positions.push_back({(i + 0.5) * kSpacing + jitter(rng), (j + 0.5) * kSpacing + jitter(rng),
                                     (k + 0.5) * kSpacing + jitter(rng)});
        packing.radii.push_back(size(rng) * kSpacing);
      }
  return packing;
}

template <class History>
void expect_same_bits(const SimulationState<History>& a, const SimulationState<History>& b) {
  EXPECT_TRUE(same_bits(a.cell_edges, b.cell_edges));
  EXPECT_TRUE(same_bits(a.true_strain_rates, b.true_strain_rates));
  EXPECT_TRUE(same_bits(a.last_deformation_rate, b.last_deformation_rate));
  EXPECT_TRUE(same_bits(a.reference_edges, b.reference_edges));
  EXPECT_EQ(a.step_count, b.step_count);
  EXPECT_EQ(a.rebuild_count, b.rebuild_count);
  EXPECT_EQ(a.broken_bonds, b.broken_bonds);
  EXPECT_TRUE(same_bits(a.list_range, b.list_range));
  EXPECT_TRUE(same_bits(a.scaled_position, b.scaled_position));
  EXPECT_TRUE(same_bits(a.radius, b.radius));
  EXPECT_TRUE(same_bits(a.mass, b.mass));
  EXPECT_TRUE(same_bits(a.velocity, b.velocity));
  EXPECT_TRUE(same_bits(a.force, b.force));
  EXPECT_TRUE(same_bits(a.original_index, b.original_index));
  EXPECT_TRUE(same_bits(a.reference_position, b.reference_position));
  EXPECT_TRUE(same_bits(a.row_begin, b.row_begin));
  EXPECT_TRUE(same_bits(a.second, b.second));
  EXPECT_TRUE(same_bits(a.shift, b.shift));
  EXPECT_TRUE(same_bits(a.history, b.history));
}

TEST(Checkpoint, RestoredSceneContinuesWithTheSameBits) {
  const Material material;
  const HertzMindlin law(HertzMindlin::Params::from(material, 0.3, 0.0159));
  const double smallest_radius = 0.5 * kSpacing;
  const SimulationConfig config{0.2 * material.rayleigh_time(smallest_radius), 0.02 * kSpacing, 2, true};
  Simulation<HertzMindlin> original(jittered_lattice(), material, law, config);
  original.set_true_strain_rates({2e-3, 1e-3, 3e-3});  // 1/s, compression
  original.run(300);

  const SimulationState<HertzMindlin::History> saved = original.state();
  std::size_t sticking = 0;
  for (const auto& history : saved.history) sticking += history.tangential_stiffness != 0.0;
  ASSERT_GT(sticking, 100u) << "the scene should have tangential history to carry over";

  const fs::path path = scratch("scene.ckp");
  SimulationState<HertzMindlin::History> with_breaks = saved;  // no bond breaks under Hertz–Mindlin
  with_breaks.broken_bonds = 17;
  CheckpointWriter writer;
  put_state(writer, "shear", saved);
  put_state(writer, "with_breaks", with_breaks);  // two states side by side under their prefixes
  writer.put_string("stage", "shear");
  writer.commit(path);
  const CheckpointReader reader(path);
  const auto loaded = get_state<HertzMindlin::History>(reader, "shear");
  expect_same_bits(saved, loaded);
  expect_same_bits(with_breaks, get_state<HertzMindlin::History>(reader, "with_breaks"));
  EXPECT_THROW(get_state<BondedHertzMindlin::History>(reader, "shear"), CheckpointError);  // another law's history

  Simulation<HertzMindlin> restored(loaded, law, config);
  const std::int64_t rebuilds_before = original.rebuild_count();
  original.run(300);
  restored.run(300);
  EXPECT_GT(original.rebuild_count(), rebuilds_before) << "the continued run should rebuild its list";
  expect_same_bits(original.state(), restored.state());
}

}  // namespace
}  // namespace triax
