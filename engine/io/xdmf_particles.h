#pragma once
// XDMF 3 side files that let ParaView (readers Xdmf3ReaderS and Xdmf3ReaderT, its default for
// .xdmf) show the snapshots kept in an HDF5 file, without copying them. Each file is a temporal
// collection of one kind of grid, one per snapshot, whose topology, geometry and attributes are
// hyperslabs (one snapshot row) of the time-dependent datasets: the particles (Polyvertex), the
// cell (one hexahedron), or pairs of particles (Polyline: the bonds, the contacts). One kind per
// file, not a spatial collection per snapshot: the Xdmf3 readers name a collection's blocks by
// time step or not at all, so that ParaView could not pick one kind by name at every time, and
// each file opens as its own source with its own representation.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace triax {

struct XdmfParticleSeries {
  std::string hdf5_file;         ///< the HDF5 file as the .xdmf names it, relative to the .xdmf's folder
  std::string position_dataset;  ///< [snapshots][particles][3] float64, m
  std::string velocity_dataset;  ///< [snapshots][particles][3] float64, m/s
  std::string radius_dataset;    ///< [snapshots][particles] float64, m
  std::string id_dataset;        ///< [snapshots][particles] int64, each row 0..particles-1
  std::size_t particles = 0;
  std::vector<std::int64_t> steps;  ///< one per snapshot, in row order of the datasets
  std::vector<double> times;        ///< s, one per snapshot
  /// The Time of each snapshot in the document; empty: `times`. The shear's files give the axial
  /// true strain here, so that ParaView's time slider reads εa.
  std::vector<double> time_values;
};

/// Pairs of particles per snapshot (/connectivity/<name>/value, [snapshots][width][2] int64, the
/// first counts[row] of a row in use), drawn as segments between the particles' positions.
struct XdmfPairSeries {
  std::string dataset;
  /// [snapshots][width][3] int32, the second particle's periodic image: a cell attribute `image`.
  std::string image_dataset;
  std::size_t width = 0;
  std::vector<std::int64_t> counts;
  /// Cell attributes (name, [snapshots][width][3] float64 dataset), e.g. the contacts' forces.
  std::vector<std::pair<std::string, std::string>> vectors;
};

/// The particles: a Polyvertex grid per snapshot with point arrays radius and velocity.
std::string particle_series_xdmf(const XdmfParticleSeries& series);
/// The cell [0, Lx] × [0, Ly] × [0, Lz] of each snapshot (edges Lx Ly Lz per snapshot, m), one
/// hexahedron with its corners inline.
std::string cell_series_xdmf(const XdmfParticleSeries& series, std::span<const double> box_edges);
/// A Polyline grid per snapshot, one segment per pair over the snapshot's particle positions, with
/// cell arrays `image` and the pairs' vectors. A snapshot without pairs holds one zero-length
/// segment (particle 0 to itself, image 0, vectors 0): the Xdmf3 readers abort on an empty grid.
std::string pair_series_xdmf(const XdmfParticleSeries& series, std::string_view name, const XdmfPairSeries& pairs);

/// Writes a document to `path` through a temporary file and a rename, so that a reader (or a
/// killed writer) never leaves half a file behind. Throws OutputFileError.
void write_xdmf_file(const std::string& document, const std::filesystem::path& path);
inline void write_particle_series_xdmf(const XdmfParticleSeries& series, const std::filesystem::path& path) {
  write_xdmf_file(particle_series_xdmf(series), path);
}

}  // namespace triax
