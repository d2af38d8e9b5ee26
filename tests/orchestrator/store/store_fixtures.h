#pragma once
// What the tests of the results database and of the cluster merge share: a scratch folder, raw
// sqlite3 reads that do not go through the store under test, node specs, a hand-moved clock and
// a synthetic case result.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "orchestrator/store/results_store.h"

namespace triax::test {

namespace fs = std::filesystem;

/// A fresh folder per test, removed afterwards.
class ScratchFolder {
 public:
  ScratchFolder() {
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ =
        fs::temp_directory_path() / fmt::format("triax-test-{}-{}-{}", getpid(), test->test_suite_name(), test->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchFolder() { fs::remove_all(path_); }
  [[nodiscard]] fs::path file(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

/// The first column of the first row of `sql`, read by a raw sqlite3 connection ('' for NULL or no row).
inline std::string raw_scalar(const fs::path& database, const std::string& sql) {
  sqlite3* connection = nullptr;
  EXPECT_EQ(sqlite3_open_v2(database.c_str(), &connection, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* statement = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(connection, sql.c_str(), -1, &statement, nullptr), SQLITE_OK)
      << sqlite3_errmsg(connection) << " in " << sql;
  std::string value;
  if (statement && sqlite3_step(statement) == SQLITE_ROW) {
    const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(statement, 0));
    if (text) value = text;
  }
  sqlite3_finalize(statement);
  sqlite3_close(connection);
  return value;
}

inline void raw_execute(const fs::path& database, const std::string& sql) {
  sqlite3* connection = nullptr;
  ASSERT_EQ(sqlite3_open(database.c_str(), &connection), SQLITE_OK);
  char* message = nullptr;
  EXPECT_EQ(sqlite3_exec(connection, sql.c_str(), nullptr, nullptr, &message), SQLITE_OK) << (message ? message : "");
  sqlite3_free(message);
  sqlite3_close(connection);
}

inline std::string error_of(const std::function<void()>& action) {
  try {
    action();
  } catch (const StoreError& error) {
    return error.what();
  }
  return {};
}

inline NodeSpec case_node(const std::string& key, const std::string& depends_on = {}) {
  NodeSpec node;
  node.key = key;
  node.kind = NodeKind::triaxial_case;
  node.label = "case " + key;
  node.parameters_json = fmt::format(R"({{"name":"{}"}})", key);
  node.depends_on = depends_on;
  return node;
}

inline NodeSpec preparation_node(const std::string& key) {
  NodeSpec node = case_node(key);
  node.kind = NodeKind::preparation;
  node.label = "preparation " + key;
  return node;
}

/// A clock the test moves by hand, shared by several stores.
struct ManualClock {
  std::shared_ptr<std::atomic<double>> seconds = std::make_shared<std::atomic<double>>(1.7e9);
  [[nodiscard]] StoreOptions options() const {
    StoreOptions options;
    options.clock = [seconds = seconds] { return seconds->load(); };
    return options;
  }
  void set(double value) const { seconds->store(value); }
};

/// A shear of `count` rows up to εa = 0.46, the strain growing faster at the end (as the true strain
/// of a sample recorded at a fixed step interval need not be uniform), with q peaking at row `peak`.
inline std::vector<SeriesRow> synthetic_shear(int count, int peak) {
  std::vector<SeriesRow> rows;
  for (int k = 0; k < count; ++k) {
    SeriesRow row;
    row.step = 1000 + k;
    row.stage = static_cast<int>(StageId::shear);
    const double fraction = static_cast<double>(k) / (count - 1);
    row.axial_strain = 0.46 * fraction * fraction;
    row.deviator_stress = 500e3 * (1.0 - std::exp(-20.0 * row.axial_strain));
    if (k == peak) row.deviator_stress = 2e6;  // a spike, so only this row can be the peak
    row.mean_stress = 300e3 + row.deviator_stress / 3.0;
    row.sigma_x = row.sigma_y = 300e3;
    row.sigma_z = 300e3 + row.deviator_stress;
    row.void_ratio = 0.7 - 0.01 * fraction;
    row.bonds_intact = 1000 - k / 10;
    row.contacts = 10000 + k;
    row.coordination = 4.5;
    rows.push_back(row);
  }
  return rows;
}

inline CaseRecord example_case_record() {
  CaseRecord record;
  record.density = "loose";
  record.confining_pressure_pa = 300e3;
  record.bond_strength_j_m2 = 20.0;
  record.seed = 7;
  record.particle_count = 5206;
  record.fidelity = "paper";
  record.shear_strain_rate = 1e-4;
  record.code_version = "test";
  record.build_type = "Release";
  record.host = "here";
  return record;
}

}  // namespace triax::test
