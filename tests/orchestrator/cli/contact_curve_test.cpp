// `triax contact-curve`, run as the built executable; its CSV is checked against the JKR and Hertz
// relations of docs/model.md#hertz-normal-force and #cement-bond evaluated here.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

namespace {

constexpr double pi = std::numbers::pi;

struct Row {
  long step;
  double overlap, tangential_displacement, normal_force, tangential_force;
  std::string state;
};

struct CommandResult {
  int exit_code;
  std::string header;
  std::vector<Row> rows;
  std::string error;  // standard error
};

std::filesystem::path scratch(const std::string& name) {
  return std::filesystem::path(::testing::TempDir()) /
         ("contact_curve_test_" + std::to_string(::getpid()) + "_" + name);
}

std::string slurp(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

CommandResult run_contact_curve(const std::string& arguments) {
  const auto out = scratch("stdout.csv"), err = scratch("stderr.txt");
  const std::string command = std::string("'") + TRIAX_EXECUTABLE + "' contact-curve " + arguments + " > '" +
                              out.string() + "' 2> '" + err.string() + "'";
  const int status = std::system(command.c_str());
  CommandResult result{WIFEXITED(status) ? WEXITSTATUS(status) : -1, {}, {}, slurp(err)};
  std::ifstream in(out);
  std::getline(in, result.header);
  for (std::string line; std::getline(in, line);) {
    std::stringstream s(line);
    Row r;
    std::string field;
    std::getline(s, field, ',');
    r.step = std::stol(field);
    for (double* value : {&r.overlap, &r.tangential_displacement, &r.normal_force, &r.tangential_force}) {
      std::getline(s, field, ',');
      *value = std::stod(field);
    }
    std::getline(s, r.state);
    result.rows.push_back(r);
  }
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return result;
}

// Reference pair: radii 0.1 and 0.075 mm, E = 70 GPa, ν = 0.3.
const double effective_radius = 1.0 / (1.0 / 1e-4 + 1.0 / 7.5e-5);
const double effective_modulus = 70e9 / (2.0 * (1.0 - 0.09));

double jkr_critical_force(double gamma) { return 1.5 * pi * gamma * effective_radius; }  // eq. jkr-critical-force
double jkr_break_overlap(double gamma) {  // −αf / 3^(2/3), eq. jkr-failure-overlap
  const double fnc = jkr_critical_force(gamma);
  return -std::cbrt(3.0 * fnc * fnc / (16.0 * effective_radius * effective_modulus * effective_modulus)) /
         std::pow(3.0, 2.0 / 3.0);
}
/// Fn at overlap α on the stable branch: bisection on eq. jkr-overlap, then eq. jkr-force.
double jkr_force(double gamma, double overlap) {
  const double r = effective_radius, e = effective_modulus;
  auto alpha = [&](double a) { return a * a / r - std::sqrt(2.0 * pi * gamma * a / e); };
  double lo = std::cbrt(3.0 * r * jkr_critical_force(gamma) / (4.0 * e)), hi = 1e-3;
  for (int k = 0; k < 4000; ++k) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (alpha(mid) < overlap ? lo : hi) = mid;
  }
  const double a = 0.5 * (lo + hi);
  return 4.0 * e * a * a * a / (3.0 * r) - std::sqrt(8.0 * pi * gamma * e * a * a * a);
}
double hertz_force(double overlap) {
  return overlap > 0 ? 4.0 / 3.0 * effective_modulus * std::sqrt(effective_radius) * std::pow(overlap, 1.5) : 0.0;
}

const std::string pair_options = "--radius1 1e-4 --radius2 7.5e-5";

TEST(ContactCurve, BondedRampBreaksAtTheMaximumTension) {
  const double gamma = 20.0;
  const CommandResult r = run_contact_curve(pair_options + " --gamma 20 --bonded --from 2e-8 --to -2e-8 --points 4001");
  ASSERT_EQ(r.exit_code, 0) << r.error;
  EXPECT_EQ(r.header, "step,overlap_m,tangential_displacement_m,normal_force_N,tangential_force_N,state");
  ASSERT_EQ(r.rows.size(), 4001u);
  EXPECT_DOUBLE_EQ(r.rows.front().overlap, 2e-8);
  EXPECT_DOUBLE_EQ(r.rows.back().overlap, -2e-8);
  const double fnc = jkr_critical_force(gamma), break_overlap = jkr_break_overlap(gamma);
  std::size_t first_broken = r.rows.size();
  for (std::size_t k = 0; k < r.rows.size(); ++k) {
    const Row& row = r.rows[k];
    EXPECT_EQ(row.step, static_cast<long>(k));
    EXPECT_EQ(row.tangential_displacement, 0.0);
    EXPECT_EQ(row.tangential_force, 0.0);
    if (row.state == "broken") {
      if (first_broken == r.rows.size()) first_broken = k;
      EXPECT_EQ(row.normal_force, 0.0);
      continue;
    }
    ASSERT_EQ(first_broken, r.rows.size()) << "bonded again after the break, row " << k;
    ASSERT_EQ(row.state, "bonded") << k;
    EXPECT_GT(row.overlap, break_overlap);
    EXPECT_NEAR(row.normal_force, jkr_force(gamma, row.overlap), 1e-12 * std::max(fnc, std::abs(row.normal_force)));
    if (k > 0) {
      EXPECT_LT(row.normal_force, r.rows[k - 1].normal_force) << k;  // unloading: Fn falls monotonically
    }
  }
  // The transition is at the break overlap: the last bonded row is inside, the first broken beyond.
  ASSERT_LT(first_broken, r.rows.size());
  ASSERT_GT(first_broken, 0u);
  EXPECT_GT(r.rows[first_broken - 1].overlap, break_overlap);
  EXPECT_LE(r.rows[first_broken].overlap, break_overlap);
  EXPECT_NEAR(r.rows[first_broken - 1].normal_force, -fnc, 1e-6 * fnc);  // at the maximum tension
  for (std::size_t k = first_broken; k < r.rows.size(); ++k) EXPECT_EQ(r.rows[k].state, "broken");
}

TEST(ContactCurve, PathFileBreakThenPlainHertzWithTangentialMotion) {
  const auto path = scratch("path.txt");
  {
    std::ofstream out(path);
    out << "overlap_m,tangential_displacement_m\n# pull apart past the break, then press again and shear\n";
    for (int k = 0; k <= 100; ++k) out << 1e-8 - 4e-8 * k / 100.0 << " 0\n";
    for (int k = 0; k <= 100; ++k) out << -3e-8 + 6e-8 * k / 100.0 << ", " << 2e-10 * k << "\n";
  }
  const CommandResult r = run_contact_curve(pair_options + " --gamma 10 --bonded --path '" + path.string() + "'");
  std::filesystem::remove(path);
  ASSERT_EQ(r.exit_code, 0) << r.error;
  ASSERT_EQ(r.rows.size(), 202u);
  EXPECT_EQ(r.rows.front().state, "bonded");
  EXPECT_EQ(r.rows.back().state, "broken");  // never re-bonds
  for (std::size_t k = 101; k < r.rows.size(); ++k) {
    const Row& row = r.rows[k];
    EXPECT_EQ(row.state, "broken");
    EXPECT_NEAR(row.normal_force, hertz_force(row.overlap), 1e-13 * std::max(1e-3, row.normal_force)) << k;
    if (row.overlap <= 0.0) {
      EXPECT_EQ(row.tangential_force, 0.0);
    }
  }
  EXPECT_GT(r.rows.back().tangential_force, 0.0);  // sheared along +y: Ft on sphere 1 along +y
  EXPECT_LE(r.rows.back().tangential_force, 0.3 * r.rows.back().normal_force * (1.0 + 1e-12));
}

TEST(ContactCurve, UnbondedRampIsHertz) {
  const CommandResult r = run_contact_curve(pair_options + " --from -1e-8 --to 3e-8 --points 41");
  ASSERT_EQ(r.exit_code, 0) << r.error;
  ASSERT_EQ(r.rows.size(), 41u);
  for (const Row& row : r.rows) {
    EXPECT_EQ(row.state, "hertz");
    EXPECT_NEAR(row.normal_force, hertz_force(row.overlap), 1e-13 * std::max(1e-3, row.normal_force));
  }
}

TEST(ContactCurve, InvalidArgumentsNameTheOptionValueAndRange) {
  CommandResult r = run_contact_curve("--radius1 -1 --radius2 7.5e-5 --from 0 --to 1e-8");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--radius1"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("-1"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("> 0"), std::string::npos) << r.error;
  r = run_contact_curve(pair_options + " --bonded --from 1e-8 --to -1e-8");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--gamma"), std::string::npos) << r.error;
  r = run_contact_curve(pair_options + " --poisson-ratio 0.7 --from 1e-8 --to -1e-8");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--poisson-ratio = 0.7"), std::string::npos) << r.error;
  r = run_contact_curve(pair_options + " --from 1e-8 --to -1e-8 --points 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--points"), std::string::npos) << r.error;
  r = run_contact_curve(pair_options + " --from 1 --to 0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--from = 1"), std::string::npos) << r.error;
  r = run_contact_curve(pair_options);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--path"), std::string::npos) << r.error;
}

TEST(ContactCurve, PlotWritesAPng) {
  const auto csv = scratch("curve.csv"), png = scratch("curve.png");
  const CommandResult r =
      run_contact_curve(pair_options + " --gamma 20 --bonded --from 2e-8 --to -2e-8 --points 201 --out '" +
                        csv.string() + "' --plot '" + png.string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.error;
  EXPECT_TRUE(r.rows.empty());  // the CSV went to --out
  const std::string written = slurp(csv);
  EXPECT_EQ(written.rfind("step,overlap_m,", 0), 0u);
  const std::string image = slurp(png);
  ASSERT_GE(image.size(), 8u);
  EXPECT_EQ(image.substr(1, 3), "PNG");
  std::filesystem::remove(csv);
  std::filesystem::remove(png);
}

}  // namespace
