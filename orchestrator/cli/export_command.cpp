// `triax export SOURCE --out FILE [--format lammps|csv|vtk] [--snapshot N]`: a prepared sample (or
// a checkpoint) or a snapshot of a case's HDF5 file as a LAMMPS data file, a packing CSV or a
// legacy VTK file (docs/output-format.md, "Exporting").
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>

#include <fmt/format.h>
#include <fmt/os.h>

#include "engine/io/checkpoint_file.h"
#include "engine/io/hdf5_support.h"
#include "engine/io/packing_io.h"
#include "engine/particles/packing.h"
#include "orchestrator/cli/arguments.h"
#include "orchestrator/cli/command.h"

namespace triax::cli {
namespace {

constexpr const char* kUsage =
    "usage: triax export SOURCE --out FILE [--format lammps|csv|vtk] [--snapshot N]\n"
    "  Writes the spheres of SOURCE, a prepared sample (results/preparations/*.prepared) or a checkpoint,\n"
    "  or snapshot N (0, 1, ...; default the last) of a case's HDF5 file (.h5), as\n"
    "    lammps  a LAMMPS data file, atom_style sphere (read_data; diameter, density, x, y, z, velocities)\n"
    "    csv     x,y,z,radius,vx,vy,vz with the cell in a '# cell Lx Ly Lz' comment (triax's packing CSV)\n"
    "    vtk     legacy VTK polydata: one vertex per sphere, point data radius and velocity\n"
    "  The format defaults to FILE's extension (.data or .lmp, .csv, .vtk). SI units; the cell is\n"
    "  [0, Lx] × [0, Ly] × [0, Lz], periodic.\n";

/// A sphere-by-sphere copy of the scene in a prepared sample or checkpoint, in the particles'
/// original order, wrapped into the cell; the density (kg/m³) from the first sphere's mass.
Packing packing_of_checkpoint(const std::filesystem::path& path, double& density) {
  const CheckpointReader reader(path);
  Packing packing;
  packing.cell_edges = reader.get_value<Vec3>("scene/cell_edges");
  const auto scaled = reader.get<Vec3>("scene/scaled_position");
  const auto radius = reader.get<double>("scene/radius");
  const auto mass = reader.get<double>("scene/mass");
  const auto velocity = reader.get<Vec3>("scene/velocity");
  const auto original = reader.get<std::uint32_t>("scene/original_index");
  const std::size_t n = radius.size();
  if (scaled.size() != n || mass.size() != n || velocity.size() != n || original.size() != n)
    throw UsageError(fmt::format("{}: the scene's records have different lengths", path.string()));
  packing.positions.resize(n);
  packing.radii.resize(n);
  packing.velocities.resize(n);
  const auto wrapped = [](double s) { return s - std::floor(s); };
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = original[k];
    if (i >= n) throw UsageError(fmt::format("{}: particle index {} out of range", path.string(), i));
    packing.positions[i] = {wrapped(scaled[k].x) * packing.cell_edges.x, wrapped(scaled[k].y) * packing.cell_edges.y,
                            wrapped(scaled[k].z) * packing.cell_edges.z};
    packing.radii[i] = radius[k];
    packing.velocities[i] = velocity[k];
  }
  density = n > 0 ? mass[0] / (4.0 / 3.0 * std::numbers::pi * std::pow(radius[0], 3)) : 0.0;
  return packing;
}

/// Snapshot `row` (-1: the last) of a case file's /particles/all; the density from /parameters.
Packing packing_of_snapshot(const std::filesystem::path& path, long long row, double& density) {
  hdf5::Lock lock;
  const hdf5::Context ctx(path.string());
  hdf5::Handle file = ctx.check(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "cannot open the file");
  if (!hdf5::link_exists(ctx, file.get(), "particles/all/position"))
    throw UsageError(
        fmt::format("{} has no particle snapshots (set protocol.snapshot_strains in the case)", path.string()));
  const auto read = [&](const std::string& name) {
    hdf5::Handle dataset = hdf5::open_dataset(ctx, file.get(), name);
    return std::make_pair(hdf5::read_double_values(ctx, dataset.get()), hdf5::dimensions(ctx, dataset.get()));
  };
  const auto [positions, shape] = read("particles/all/position/value");
  const auto velocities = read("particles/all/velocity/value").first;
  const auto radii = read("particles/all/radius/value").first;
  const auto edges = read("particles/all/box/edges/value").first;
  const long long snapshots = static_cast<long long>(shape[0]);
  const long long chosen = row < 0 ? snapshots - 1 : row;
  if (chosen < 0 || chosen >= snapshots)
    throw UsageError(fmt::format("--snapshot {}: {} has snapshots 0 to {}", row, path.string(), snapshots - 1));
  const std::size_t n = shape[1], at = static_cast<std::size_t>(chosen);
  Packing packing;
  packing.cell_edges = {edges[3 * at], edges[3 * at + 1], edges[3 * at + 2]};
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t p = 3 * (at * n + i);
    packing.positions.push_back({positions[p], positions[p + 1], positions[p + 2]});
    packing.velocities.push_back({velocities[p], velocities[p + 1], velocities[p + 2]});
    packing.radii.push_back(radii[at * n + i]);
  }
  hdf5::Handle parameters = hdf5::open_group(ctx, file.get(), "parameters");
  density = 0.0;
  if (hdf5::has_attribute(ctx, parameters.get(), "material.density")) {
    density = hdf5::attribute_class(ctx, parameters.get(), "material.density") == H5T_STRING
                  ? std::stod(hdf5::read_string_attribute(ctx, parameters.get(), "material.density"))
                  : hdf5::read_double_attribute(ctx, parameters.get(), "material.density");
  }
  return packing;
}

void write_vtk(const Packing& packing, const std::filesystem::path& path) {
  auto out = fmt::output_file(path.string());
  out.print("# vtk DataFile Version 3.0\ntriax spheres, cell {:.17g} {:.17g} {:.17g} m\nASCII\nDATASET POLYDATA\n",
            packing.cell_edges.x, packing.cell_edges.y, packing.cell_edges.z);
  out.print("POINTS {} double\n", packing.size());
  for (const Vec3& x : packing.positions) out.print("{:.17g} {:.17g} {:.17g}\n", x.x, x.y, x.z);
  out.print("VERTICES {} {}\n", packing.size(), 2 * packing.size());
  for (std::size_t i = 0; i < packing.size(); ++i) out.print("1 {}\n", i);
  out.print("POINT_DATA {}\nSCALARS radius double 1\nLOOKUP_TABLE default\n", packing.size());
  for (const double r : packing.radii) out.print("{:.17g}\n", r);
  if (packing.velocities.size() == packing.size()) {
    out.print("VECTORS velocity double\n");
    for (const Vec3& v : packing.velocities) out.print("{:.17g} {:.17g} {:.17g}\n", v.x, v.y, v.z);
  }
}

std::string format_of(const OptionReader& options, const std::filesystem::path& out) {
  if (const auto format = options.value("format")) {
    if (*format != "lammps" && *format != "csv" && *format != "vtk")
      throw UsageError(fmt::format("--format = {}: must be lammps, csv or vtk", *format));
    return *format;
  }
  const std::string extension = out.extension().string();
  if (extension == ".data" || extension == ".lmp") return "lammps";
  if (extension == ".csv") return "csv";
  if (extension == ".vtk") return "vtk";
  throw UsageError(fmt::format("--out {}: give --format (lammps, csv or vtk), or an extension .data, .lmp, .csv, .vtk",
                               out.string()));
}

}  // namespace

int export_command(const Arguments& args) {
  const OptionReader options(args, {"out", "format", "snapshot"}, {"help"});
  if (options.flag("help") || options.positionals().size() != 1 || !options.value("out")) {
    fmt::print("{}", kUsage);
    if (!options.flag("help")) throw UsageError("expected one SOURCE and --out FILE");
    return 0;
  }
  const std::filesystem::path source = options.positionals()[0];
  if (!std::filesystem::exists(source)) throw UsageError(fmt::format("no file {}", source.string()));
  const std::filesystem::path out = *options.value("out");
  const std::string format = format_of(options, out);
  double density = 0.0;
  const bool case_file = source.extension() == ".h5";
  if (!case_file && options.value("snapshot"))
    throw UsageError("--snapshot applies to a case's .h5 file; a prepared sample holds one state");
  const Packing packing = case_file ? packing_of_snapshot(source, options.integer("snapshot", -1), density)
                                    : packing_of_checkpoint(source, density);
  if (format == "lammps") {
    if (!(density > 0.0))
      throw UsageError(fmt::format("{}: no material.density to write into the LAMMPS file", source.string()));
    write_packing_lammps(packing, density, out);
  } else if (format == "csv") {
    write_packing_csv(packing, out);
  } else {
    write_vtk(packing, out);
  }
  fmt::print("{}: {} spheres, cell {:.6g} × {:.6g} × {:.6g} mm, as {}\n", out.string(), packing.size(),
             packing.cell_edges.x * 1e3, packing.cell_edges.y * 1e3, packing.cell_edges.z * 1e3, format);
  return 0;
}

}  // namespace triax::cli
