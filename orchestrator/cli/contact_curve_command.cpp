// `triax contact-curve`: one pair of spheres driven kinematically along a prescribed path of
// (overlap, tangential displacement) through the real contact law — the same force_on_first, state
// machine and break handling as the force loop — written as CSV, optionally plotted.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "engine/contact/bonded_hertz_mindlin.h"
#include "engine/material/material.h"
#include "engine/protocol/case_description.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"
#include "orchestrator/cli/plotting_scripts.h"

namespace triax::cli {
namespace {

constexpr std::string_view usage =
    "usage: triax contact-curve --radius1 M --radius2 M [material and bond options] PATH [--out FILE] [--plot "
    "FILE.png]\n"
    "  Drives one pair of spheres along a prescribed path through the contact law of the simulation\n"
    "  (Hertz–Mindlin–Thornton, modified JKR bond when bonded; normal along x, tangential motion along y,\n"
    "  time step 1 s) and writes CSV:\n"
    "    step,overlap_m,tangential_displacement_m,normal_force_N,tangential_force_N,state\n"
    "  normal_force_N: elastic normal force, positive repulsive (negative: bond in tension);\n"
    "  tangential_force_N: elastic tangential force on sphere 1 along y (positive along the displacement of\n"
    "  sphere 2 relative to sphere 1); state: hertz, bonded or broken.\n"
    "options:\n"
    "  --radius1 M, --radius2 M   sphere radii, m (> 0, required)\n"
    "  --young-modulus PA         E, Pa (> 0; default 70e9)\n"
    "  --poisson-ratio NU         ν (in (-1, 0.5); default 0.3)\n"
    "  --friction MU              Coulomb μ (>= 0; default 0.3)\n"
    "  --gamma J_PER_M2           bond strength Γ, J/m² (>= 0; default 0)\n"
    "  --bonded                   the pair starts bonded (needs --gamma > 0 and a first overlap > 0)\n"
    "path (one of):\n"
    "  --path FILE                two columns per line, comma or whitespace separated:\n"
    "                             overlap_m, tangential_displacement_m ('#' comments, one header line allowed)\n"
    "  --from A --to B [--points N]  overlap ramp from A to B (m, may be negative), N points (>= 2;\n"
    "                             default 1001), tangential displacement 0\n"
    "  --out FILE                 CSV destination (default: standard output)\n"
    "  --plot FILE.png            also plot normal force against overlap (python3 + matplotlib)\n";

/// One point of the prescribed path.
struct PathPoint {
  double overlap;                  ///< α, m (> 0 pressed)
  double tangential_displacement;  ///< of sphere 2 relative to sphere 1 along y, m
};

/// One output row: the state after the law has seen the path point.
struct CurveRow {
  PathPoint point;
  double normal_force;      ///< elastic Fn, N, positive repulsive
  double tangential_force;  ///< elastic Ft on sphere 1 along y, N
  BondState state;
};

std::string_view state_name(BondState state) {
  switch (state) {
    case BondState::hertz:
      return "hertz";
    case BondState::bonded:
      return "bonded";
    case BondState::broken:
      return "broken";
  }
  return "?";
}

/// The option's value, checked against a range; `range` describes it for the message.
template <class Allowed>
double checked_number(const OptionReader& options, const std::string& name, std::optional<double> fallback,
                      Allowed allowed, std::string_view range) {
  if (!options.value(name)) {
    if (!fallback) throw UsageError(fmt::format("--{} is required: a value {}", name, range));
    return *fallback;
  }
  const double value = options.number(name, 0.0);
  if (!std::isfinite(value) || !allowed(value))
    throw UsageError(fmt::format("--{} = {}: must be {}", name, *options.value(name), range));
  return value;
}

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::string field;
  for (char c : line) {
    if (c == ',' || c == ' ' || c == '\t' || c == ';' || c == '\r') {
      if (!field.empty()) fields.push_back(field);
      field.clear();
    } else {
      field += c;
    }
  }
  if (!field.empty()) fields.push_back(field);
  return fields;
}

std::optional<double> parse_number(const std::string& text) {
  try {
    std::size_t used = 0;
    const double value = std::stod(text, &used);
    if (used == text.size() && std::isfinite(value)) return value;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

std::vector<PathPoint> read_path(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw UsageError(fmt::format("--path {}: cannot open the file", file));
  std::vector<PathPoint> path;
  std::string line;
  bool header_allowed = true;
  for (long line_number = 1; std::getline(in, line); ++line_number) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    const std::vector<std::string> fields = split_fields(line);
    if (fields.empty()) continue;
    const auto overlap = fields.size() == 2 ? parse_number(fields[0]) : std::nullopt;
    const auto displacement = fields.size() == 2 ? parse_number(fields[1]) : std::nullopt;
    if (!overlap || !displacement) {
      if (header_allowed && fields.size() == 2) {  // a column header such as "overlap_m,tangential_displacement_m"
        header_allowed = false;
        continue;
      }
      throw UsageError(
          fmt::format("--path {}:{}: expected two finite numbers (overlap_m, tangential_displacement_m), "
                      "got '{}'",
                      file, line_number, line));
    }
    header_allowed = false;
    path.push_back({*overlap, *displacement});
  }
  if (path.empty()) throw UsageError(fmt::format("--path {}: no path points in the file", file));
  return path;
}

std::vector<PathPoint> overlap_ramp(double from, double to, long long points) {
  std::vector<PathPoint> path(static_cast<std::size_t>(points));
  for (long long k = 0; k < points; ++k) {
    const double fraction = static_cast<double>(k) / static_cast<double>(points - 1);
    path[static_cast<std::size_t>(k)] = {k + 1 == points ? to : from + (to - from) * fraction, 0.0};
  }
  return path;
}

/// Drives the pair through the law exactly as the force loop does: separate when the pair stops
/// interacting (which breaks a bond), force_on_first otherwise, then collect and clear a break.
std::vector<CurveRow> drive(const BondedHertzMindlin& law, double effective_radius, double effective_mass,
                            bool start_bonded, const std::vector<PathPoint>& path) {
  using Law = BondedHertzMindlin;
  constexpr double time_step = 1.0;  // s: velocities are displacement increments
  Law::History history{};
  if (start_bonded) law.bond(history, path.front().overlap, effective_radius);
  std::vector<CurveRow> rows;
  rows.reserve(path.size());
  double previous_displacement = 0.0;
  for (const PathPoint& point : path) {
    ContactKinematics contact;
    contact.overlap = point.overlap;
    contact.normal = {1.0, 0.0, 0.0};
    contact.relative_velocity = {0.0, (point.tangential_displacement - previous_displacement) / time_step, 0.0};
    contact.effective_radius = effective_radius;
    contact.effective_mass = effective_mass;
    previous_displacement = point.tangential_displacement;
    if (Law::interacts(point.overlap, history)) {
      (void)law.force_on_first(contact, history, time_step);
    } else {
      Law::separate(history);
    }
    const ElasticForce elastic = Law::interacts(point.overlap, history)
                                     ? law.elastic_force(point.overlap, effective_radius, history)
                                     : ElasticForce{0.0, Vec3{}};
    rows.push_back({point, elastic.normal, elastic.tangential.y, history.state});
    if (history.just_broke) Law::clear_break(history);
  }
  return rows;
}

std::string csv_text(const std::vector<CurveRow>& rows) {
  std::string text = "step,overlap_m,tangential_displacement_m,normal_force_N,tangential_force_N,state\n";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const CurveRow& r = rows[k];
    text += fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{}\n", k, r.point.overlap, r.point.tangential_displacement,
                        r.normal_force, r.tangential_force, state_name(r.state));
  }
  return text;
}

/// Runs the plotting script on the CSV.
void plot(const std::filesystem::path& csv, const std::filesystem::path& png) {
  run_plotting_script("contact_curve.py", {csv.string(), png.string()}, png.string());
}

}  // namespace

int contact_curve_command(const Arguments& args) {
  static const CommandLine line{std::string(usage),
                                {"radius1", "radius2", "young-modulus", "poisson-ratio", "friction", "gamma", "path",
                                 "from", "to", "points", "out", "plot"},
                                {"bonded"}};
  const std::optional<OptionReader> read = read_command_line(args, line);
  if (!read) return 0;
  const OptionReader& options = *read;

  const auto positive = [](double x) { return x > 0.0; };
  const auto non_negative = [](double x) { return x >= 0.0; };
  const double radius1 = checked_number(options, "radius1", std::nullopt, positive, "> 0 (sphere radius, m)");
  const double radius2 = checked_number(options, "radius2", std::nullopt, positive, "> 0 (sphere radius, m)");
  Material material;
  material.young_modulus =
      checked_number(options, "young-modulus", material.young_modulus, positive, "> 0 (Young's modulus, Pa)");
  material.poisson_ratio = checked_number(
      options, "poisson-ratio", material.poisson_ratio, [](double x) { return x > -1.0 && x < 0.5; }, "in (-1, 0.5)");
  const double friction = checked_number(options, "friction", 0.3, non_negative, ">= 0 (Coulomb coefficient)");
  const double bond_strength = checked_number(options, "gamma", 0.0, non_negative, ">= 0 (work of adhesion, J/m²)");
  const bool start_bonded = options.flag("bonded");
  if (start_bonded && !(bond_strength > 0.0))
    throw UsageError(fmt::format("--bonded needs --gamma > 0 (J/m²), got --gamma {}", bond_strength));

  // Overlaps beyond these are not a pair of spheres any more: the centres would cross, or one
  // sphere would be pressed past the other's centre.
  const double min_overlap = -(radius1 + radius2), max_overlap = std::min(radius1, radius2);
  const std::string overlap_range =
      fmt::format("in [{:g}, {:g}] m (-(radius1 + radius2) to min(radius1, radius2))", min_overlap, max_overlap);
  const auto in_overlap_range = [&](double x) { return x >= min_overlap && x <= max_overlap; };

  std::vector<PathPoint> path;
  const bool ramp = options.value("from") || options.value("to") || options.value("points");
  if (options.value("path")) {
    if (ramp) throw UsageError("--path and --from/--to/--points are exclusive: give one path");
    path = read_path(*options.value("path"));
    for (std::size_t k = 0; k < path.size(); ++k)
      if (!in_overlap_range(path[k].overlap))
        throw UsageError(fmt::format("--path {}: point {}: overlap {} m must be {}", *options.value("path"), k + 1,
                                     path[k].overlap, overlap_range));
  } else {
    if (!options.value("from") || !options.value("to"))
      throw UsageError("give a path: --path FILE, or an overlap ramp --from A --to B [--points N]");
    const double from = checked_number(options, "from", std::nullopt, in_overlap_range, overlap_range);
    const double to = checked_number(options, "to", std::nullopt, in_overlap_range, overlap_range);
    const long long points = options.integer("points", 1001);
    if (points < 2 || points > 10'000'000)
      throw UsageError(fmt::format("--points = {}: must be in [2, 10000000]", points));
    path = overlap_ramp(from, to, points);
  }
  if (start_bonded && !(path.front().overlap > 0.0))
    throw UsageError(
        fmt::format("--bonded: the path must start touching (overlap > 0) to form the bond, "
                    "its first overlap is {} m",
                    path.front().overlap));

  const double damping = CaseDescription{}.damping_beta();  // β of the cases, s (not in the elastic output)
  const BondedHertzMindlin law{BondedHertzMindlin::Params::from(material, friction, damping, bond_strength)};
  const std::vector<CurveRow> rows =
      drive(law, effective_radius(radius1, radius2),
            effective_mass(material.sphere_mass(radius1), material.sphere_mass(radius2)), start_bonded, path);

  // Radii or overlaps beyond double precision (1e300 m): an error, never a row of inf or nan.
  for (const CurveRow& row : rows)
    if (!std::isfinite(row.normal_force) || !std::isfinite(row.tangential_force))
      throw UsageError(
          fmt::format("the contact force at overlap {} m is not finite (normal {}, tangential {}): the "
                      "radii, moduli or overlaps are beyond what double precision represents",
                      row.point.overlap, row.normal_force, row.tangential_force));
  const std::optional<std::string> out = options.value("out");
  const std::optional<std::string> png = options.value("plot");
  const std::string csv = csv_text(rows);
  if (out) {
    write_file_atomically(*out, csv);
  } else {
    fmt::print("{}", csv);
    std::fflush(stdout);
  }
  if (png) {
    if (out) {
      plot(*out, *png);
    } else {
      const std::filesystem::path scratch =
          std::filesystem::temp_directory_path() / fmt::format("triax-contact-curve-{}.csv", ::getpid());
      write_file_atomically(scratch, csv);
      try {
        plot(scratch, *png);
      } catch (...) {
        std::filesystem::remove(scratch);
        throw;
      }
      std::filesystem::remove(scratch);
    }
  }
  return 0;
}

}  // namespace triax::cli
