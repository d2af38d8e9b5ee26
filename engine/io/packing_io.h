#pragma once
// Packing files: CSV (`x,y,z,radius`, cell edges in a `# cell Lx Ly Lz` comment) and LAMMPS data
// files (`atom_style sphere`: id type diameter density x y z [ix iy iz]).
#include <filesystem>
#include <stdexcept>
#include <string>

#include "engine/particles/packing.h"

namespace triax {

class PackingFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads a CSV or LAMMPS data file, chosen by extension (.csv, else LAMMPS data).
Packing read_packing(const std::filesystem::path& path);
Packing read_packing_csv(const std::filesystem::path& path);
Packing read_packing_lammps(const std::filesystem::path& path);

void write_packing_csv(const Packing& packing, const std::filesystem::path& path);
/// `density` (kg/m³) is written per atom as LAMMPS's sphere style requires.
void write_packing_lammps(const Packing& packing, double density, const std::filesystem::path& path);

}  // namespace triax
