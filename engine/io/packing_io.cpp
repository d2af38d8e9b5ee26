#include "engine/io/packing_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <fmt/os.h>

namespace triax {
namespace {

/// The number a whole token spells, if it does. strtod, not stod: subnormal values (which the
/// writers can print) are numbers, not range errors.
std::optional<double> to_number(const std::string& token) {
  if (token.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(token.c_str(), &end);
  if (end != token.c_str() + token.size()) return std::nullopt;
  return v;
}

std::vector<double> numbers_in(const std::string& text) {
  std::vector<double> out;
  std::string token;
  std::istringstream in(text);
  while (in >> token)
    if (const auto v = to_number(token)) out.push_back(*v);
  return out;
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) {
    field.erase(0, field.find_first_not_of(" \t\r"));
    field.erase(field.find_last_not_of(" \t\r") + 1);
    out.push_back(field);
  }
  return out;
}

double parse_number(const std::string& field, const std::filesystem::path& path, int line_number) {
  if (const auto v = to_number(field)) return *v;
  throw PackingFileError(fmt::format("{}:{}: '{}' is not a number", path.string(), line_number, field));
}

/// The first `count` whitespace-separated fields of a data-file line, each a number.
std::vector<double> leading_numbers(const std::string& row, std::size_t count, const char* layout,
                                    const std::filesystem::path& path, int line_number) {
  std::vector<std::string> fields;
  std::istringstream tokens(row);
  for (std::string field; fields.size() < count && tokens >> field;) fields.push_back(field);
  if (fields.size() < count)
    throw PackingFileError(fmt::format("{}:{}: the line needs {} ('{}')", path.string(), line_number, layout, row));
  std::vector<double> numbers;
  for (const std::string& field : fields) numbers.push_back(parse_number(field, path, line_number));
  return numbers;
}

/// Two spheres at one centre (modulo the periodic cell) have no contact normal: every quantity
/// computed from their contact would be NaN. Refused, naming both.
void check_distinct_centres(const Packing& p, const std::filesystem::path& path) {
  std::vector<std::pair<std::array<double, 3>, std::size_t>> centres(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const double wrapped = std::fmod(p.positions[i][k], p.cell_edges[k]);
      centres[i].first[k] = wrapped < 0.0 ? wrapped + p.cell_edges[k] : wrapped;
    }
    centres[i].second = i;
  }
  std::sort(centres.begin(), centres.end());
  for (std::size_t k = 1; k < centres.size(); ++k)
    if (centres[k].first == centres[k - 1].first) {
      const std::size_t i = std::min(centres[k].second, centres[k - 1].second);
      const std::size_t j = std::max(centres[k].second, centres[k - 1].second);
      throw PackingFileError(fmt::format(
          "{}: particles {} and {} have the same centre ({:.17g}, {:.17g}, {:.17g}) m{}; the spheres of a packing "
          "must have distinct centres (their contact would have no direction)",
          path.string(), i + 1, j + 1, p.positions[j].x, p.positions[j].y, p.positions[j].z,
          p.positions[i] == p.positions[j] ? "" : " modulo the periodic cell"));
    }
}

void check_packing(const Packing& p, const std::filesystem::path& path) {
  for (int k = 0; k < 3; ++k)
    if (!(p.cell_edges[k] > 0.0) || !std::isfinite(p.cell_edges[k]))
      throw PackingFileError(fmt::format("{}: cell edge {} is {} m; it must be positive and finite", path.string(),
                                         "xyz"[k], p.cell_edges[k]));
  if (p.size() == 0) throw PackingFileError(fmt::format("{}: no particles", path.string()));
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!(p.radii[i] > 0.0) || !std::isfinite(p.radii[i]))
      throw PackingFileError(fmt::format("{}: particle {} has radius {} m; it must be positive and finite",
                                         path.string(), i + 1, p.radii[i]));
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(p.positions[i][k]))
        throw PackingFileError(fmt::format("{}: particle {} has {} = {} m; coordinates must be finite", path.string(),
                                           i + 1, "xyz"[k], p.positions[i][k]));
  }
  check_distinct_centres(p, path);
}

}  // namespace

Packing read_packing(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".csv" ? read_packing_csv(path) : read_packing_lammps(path);
}

Packing read_packing_csv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw PackingFileError(fmt::format("cannot open packing file {}", path.string()));
  Packing p;
  bool have_cell = false, have_header = false;
  std::map<std::string, std::size_t> column;
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    if (line[0] == '#') {
      // "# cell Lx Ly Lz" or "# periodic cuboid cell from the origin: Lx Ly Lz (m)"
      const auto at = line.find("cell");
      if (at != std::string::npos) {
        std::string rest = line.substr(at + 4);
        const auto colon = rest.find(':');
        if (colon != std::string::npos) rest = rest.substr(colon + 1);
        const auto numbers = numbers_in(rest);
        if (numbers.size() >= 3) {
          p.cell_edges = {numbers[0], numbers[1], numbers[2]};
          have_cell = true;
        }
      }
      continue;
    }
    const auto fields = split_csv(line);
    if (!have_header) {
      for (std::size_t k = 0; k < fields.size(); ++k) column[fields[k]] = k;
      for (const char* name : {"x", "y", "z", "radius"})
        if (!column.count(name))
          throw PackingFileError(
              fmt::format("{}:{}: header must name columns x,y,z,radius (got '{}')", path.string(), line_number, line));
      have_header = true;
      continue;
    }
    if (fields.size() < column.size())
      throw PackingFileError(
          fmt::format("{}:{}: expected {} fields, got {}", path.string(), line_number, column.size(), fields.size()));
    auto get = [&](const char* name) { return parse_number(fields[column.at(name)], path, line_number); };
    p.positions.push_back({get("x"), get("y"), get("z")});
    p.radii.push_back(get("radius"));
    if (column.count("vx") && column.count("vy") && column.count("vz"))
      p.velocities.push_back({get("vx"), get("vy"), get("vz")});
  }
  if (!have_cell)
    throw PackingFileError(fmt::format("{}: no cell edges; add a line '# cell Lx Ly Lz' (m)", path.string()));
  if (!p.velocities.empty() && p.velocities.size() != p.radii.size()) p.velocities.clear();
  check_packing(p, path);
  return p;
}

Packing read_packing_lammps(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw PackingFileError(fmt::format("cannot open packing file {}", path.string()));
  std::string line;
  std::getline(in, line);  // title line
  int line_number = 1;
  std::size_t atoms = 0;
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  struct Atom {
    long id;
    Vec3 x;
    double radius;
    Vec3 v;
  };
  std::vector<Atom> read;
  std::map<long, Vec3> velocities;
  auto strip = [](std::string s) {
    const auto hash = s.find('#');
    if (hash != std::string::npos) s = s.substr(0, hash);
    s.erase(0, s.find_first_not_of(" \t\r"));
    s.erase(s.find_last_not_of(" \t\r") + 1);
    return s;
  };
  while (std::getline(in, line)) {
    ++line_number;
    const std::string text = strip(line);
    if (text.empty()) continue;
    if (text.find("atoms") != std::string::npos && text.find("atom types") == std::string::npos) {
      std::istringstream header(text);
      std::string count;
      header >> count;
      const double value = parse_number(count, path, line_number);
      if (!(value >= 1.0) || value != std::floor(value))
        throw PackingFileError(
            fmt::format("{}:{}: atom count '{}' must be a positive integer", path.string(), line_number, count));
      atoms = static_cast<std::size_t>(value);
    } else if (text.find("xlo xhi") != std::string::npos || text.find("ylo yhi") != std::string::npos ||
               text.find("zlo zhi") != std::string::npos) {
      const int k = text.find("xlo") != std::string::npos ? 0 : (text.find("ylo") != std::string::npos ? 1 : 2);
      const auto numbers = numbers_in(text);
      if (numbers.size() < 2) throw PackingFileError(fmt::format("{}:{}: bad box line", path.string(), line_number));
      lo[k] = numbers[0];
      hi[k] = numbers[1];
    } else if (text == "Atoms" || text.rfind("Atoms", 0) == 0) {
      if (line.find('#') != std::string::npos && line.find("sphere") == std::string::npos)
        throw PackingFileError(
            fmt::format("{}:{}: only atom_style sphere is supported ('{}')", path.string(), line_number, line));
      while (read.size() < atoms && std::getline(in, line)) {
        ++line_number;
        const std::string row = strip(line);
        if (row.empty()) continue;
        const auto v = leading_numbers(row, 7, "id type diameter density x y z", path, line_number);
        read.push_back({static_cast<long>(v[0]), {v[4] - lo[0], v[5] - lo[1], v[6] - lo[2]}, 0.5 * v[2], {}});
      }
    } else if (text == "Velocities") {
      std::size_t count = 0;
      while (count < atoms && std::getline(in, line)) {
        ++line_number;
        const std::string row = strip(line);
        if (row.empty()) continue;
        const auto v = leading_numbers(row, 4, "id vx vy vz", path, line_number);
        velocities[static_cast<long>(v[0])] = {v[1], v[2], v[3]};
        ++count;
      }
    }
  }
  if (read.size() != atoms || atoms == 0)
    throw PackingFileError(fmt::format("{}: header says {} atoms, found {}", path.string(), atoms, read.size()));
  std::sort(read.begin(), read.end(), [](const Atom& a, const Atom& b) { return a.id < b.id; });
  Packing p;
  p.cell_edges = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
  for (const Atom& a : read) {
    p.positions.push_back(a.x);
    p.radii.push_back(a.radius);
  }
  if (velocities.size() == atoms)
    for (const Atom& a : read) p.velocities.push_back(velocities[a.id]);
  check_packing(p, path);
  return p;
}

void write_packing_csv(const Packing& packing, const std::filesystem::path& path) {
  auto out = fmt::output_file(path.string());
  out.print("# {} spheres\n# cell {:.17g} {:.17g} {:.17g}\n", packing.size(), packing.cell_edges.x,
            packing.cell_edges.y, packing.cell_edges.z);
  const bool with_velocity = packing.velocities.size() == packing.size();
  out.print("{}\n", with_velocity ? "x,y,z,radius,vx,vy,vz" : "x,y,z,radius");
  for (std::size_t i = 0; i < packing.size(); ++i) {
    const Vec3& x = packing.positions[i];
    out.print("{:.17g},{:.17g},{:.17g},{:.17g}", x.x, x.y, x.z, packing.radii[i]);
    if (with_velocity) {
      const Vec3& v = packing.velocities[i];
      out.print(",{:.17g},{:.17g},{:.17g}", v.x, v.y, v.z);
    }
    out.print("\n");
  }
}

void write_packing_lammps(const Packing& packing, double density, const std::filesystem::path& path) {
  auto out = fmt::output_file(path.string());
  out.print("LAMMPS data file written by triax\n\n{} atoms\n1 atom types\n\n", packing.size());
  out.print("0 {:.17g} xlo xhi\n0 {:.17g} ylo yhi\n0 {:.17g} zlo zhi\n\nAtoms # sphere\n\n", packing.cell_edges.x,
            packing.cell_edges.y, packing.cell_edges.z);
  for (std::size_t i = 0; i < packing.size(); ++i) {
    const Vec3& x = packing.positions[i];
    out.print("{} 1 {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", i + 1, 2.0 * packing.radii[i], density, x.x, x.y, x.z);
  }
  if (packing.velocities.size() == packing.size()) {
    out.print("\nVelocities\n\n");
    for (std::size_t i = 0; i < packing.size(); ++i) {
      const Vec3& v = packing.velocities[i];
      out.print("{} {:.17g} {:.17g} {:.17g} 0 0 0\n", i + 1, v.x, v.y, v.z);
    }
  }
}

}  // namespace triax
