#pragma once
// An XDMF 3 side file that lets ParaView (readers Xdmf3ReaderS and Xdmf3ReaderT, its default for
// .xdmf) show particle snapshots kept in an HDF5 file, without copying them: a temporal collection
// with one Polyvertex grid per snapshot, whose topology, geometry and attributes are hyperslabs
// (one snapshot row) of the time-dependent datasets.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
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
  /// The Time of each snapshot in the document; empty: `times`. <name>-strain.xdmf gives the
  /// axial true strain here, so that ParaView's time slider reads εa.
  std::vector<double> time_values;
  /// Cell edges Lx Ly Lz per snapshot, m; when given, each snapshot is a spatial collection of the
  /// particles and the cell [0, Lx] × [0, Ly] × [0, Lz] (one hexahedron).
  std::vector<double> box_edges;
};

/// The XDMF 3 document (plain XML, no XInclude).
std::string particle_series_xdmf(const XdmfParticleSeries& series);

/// Writes the document to `path` through a temporary file and a rename, so that a reader (or a
/// killed writer) never leaves half a file behind. Throws OutputFileError.
void write_particle_series_xdmf(const XdmfParticleSeries& series, const std::filesystem::path& path);

}  // namespace triax
