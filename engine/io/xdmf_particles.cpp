#include "engine/io/xdmf_particles.h"

#include <fstream>
#include <system_error>

#include <fmt/format.h>

#include "engine/io/output_file_error.h"

namespace triax {
namespace {

std::string xml_escaped(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

/// One snapshot row of a [snapshots][particles](components) dataset; `components` = 0 for scalars.
void append_row_slab(std::string& out, const XdmfParticleSeries& series, const std::string& dataset,
                     std::size_t row, std::size_t components, std::string_view indent) {
  const std::size_t n = series.particles, snapshots = series.steps.size();
  const std::string file_item = xml_escaped(series.hdf5_file + ":" + dataset);
  if (components == 0) {
    fmt::format_to(std::back_inserter(out),
                   "{0}<DataItem ItemType=\"HyperSlab\" Dimensions=\"{1}\" NumberType=\"Float\" Precision=\"8\">\n"
                   "{0}  <DataItem Dimensions=\"3 2\" NumberType=\"Int\" Format=\"XML\">{2} 0 1 1 1 {1}</DataItem>\n"
                   "{0}  <DataItem Dimensions=\"{3} {1}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{4}</DataItem>\n"
                   "{0}</DataItem>\n",
                   indent, n, row, snapshots, file_item);
  } else {
    fmt::format_to(std::back_inserter(out),
                   "{0}<DataItem ItemType=\"HyperSlab\" Dimensions=\"{1} {5}\" NumberType=\"Float\" Precision=\"8\">\n"
                   "{0}  <DataItem Dimensions=\"3 3\" NumberType=\"Int\" Format=\"XML\">{2} 0 0 1 1 1 1 {1} {5}</DataItem>\n"
                   "{0}  <DataItem Dimensions=\"{3} {1} {5}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{4}</DataItem>\n"
                   "{0}</DataItem>\n",
                   indent, n, row, snapshots, file_item, components);
  }
}

}  // namespace

std::string particle_series_xdmf(const XdmfParticleSeries& series) {
  std::string out =
      "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n"
      "<Xdmf Version=\"3.0\">\n"
      "  <Domain>\n"
      "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (std::size_t row = 0; row < series.steps.size(); ++row) {
    fmt::format_to(std::back_inserter(out),
                   "      <Grid Name=\"snapshot_{}_step_{}\" GridType=\"Uniform\">\n"
                   "        <Time Value=\"{:.17g}\"/>\n"
                   "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\"/>\n"
                   "        <Geometry GeometryType=\"XYZ\">\n",
                   row, series.steps[row], series.times[row], series.particles);
    append_row_slab(out, series, series.position_dataset, row, 3, "          ");
    out += "        </Geometry>\n        <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">\n";
    append_row_slab(out, series, series.radius_dataset, row, 0, "          ");
    out += "        </Attribute>\n        <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n";
    append_row_slab(out, series, series.velocity_dataset, row, 3, "          ");
    out += "        </Attribute>\n      </Grid>\n";
  }
  out += "    </Grid>\n  </Domain>\n</Xdmf>\n";
  return out;
}

void write_particle_series_xdmf(const XdmfParticleSeries& series, const std::filesystem::path& path) {
  std::filesystem::path temporary = path;
  temporary += ".tmp";
  {
    std::ofstream file(temporary, std::ios::binary | std::ios::trunc);
    file << particle_series_xdmf(series);
    file.close();
    if (!file) throw OutputFileError(fmt::format("{}: cannot write the XDMF file", temporary.string()));
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error)
    throw OutputFileError(fmt::format("{}: cannot rename {} to it: {}", path.string(), temporary.string(), error.message()));
}

}  // namespace triax
