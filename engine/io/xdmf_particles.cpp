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
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

/// One snapshot row of a [snapshots][particles](components) dataset; components = 0 for scalars.
/// XDMF 3 selects it in the path, "file:/dataset|start:stride:count:dataspace": VTK's Xdmf3
/// readers skip an XDMF 2 HyperSlab item (its type is unknown until read), but read this.
void append_row_item(std::string& out, const XdmfParticleSeries& series, const std::string& dataset, std::size_t row,
                     std::size_t components, std::string_view number_type) {
  const std::size_t n = series.particles, snapshots = series.steps.size();
  const std::string item_shape = components == 0 ? fmt::format("{}", n) : fmt::format("{} {}", n, components);
  const std::string selection =
      components == 0 ? fmt::format("{} 0:1 1:1 {}:{} {}", row, n, snapshots, n)
                      : fmt::format("{} 0 0:1 1 1:1 {} {}:{} {} {}", row, n, components, snapshots, n, components);
  fmt::format_to(std::back_inserter(out),
                 "<DataItem Dimensions=\"{}\" NumberType=\"{}\" Precision=\"8\" Format=\"HDF\">{}</DataItem>\n",
                 item_shape, number_type, xml_escaped(series.hdf5_file + ":" + dataset + "|" + selection));
}

}  // namespace

std::string particle_series_xdmf(const XdmfParticleSeries& series) {
  std::string out =
      "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n"
      "<Xdmf Version=\"3.0\">\n"
      "  <Domain>\n"
      "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const bool cell = series.box_edges.size() == 3 * series.steps.size();
  for (std::size_t row = 0; row < series.steps.size(); ++row) {
    const double time = series.time_values.size() == series.steps.size() ? series.time_values[row] : series.times[row];
    if (cell) {
      // The snapshot as a spatial collection: the cell (8 corners inline, one hexahedron), then the particles.
      const double lx = series.box_edges[3 * row], ly = series.box_edges[3 * row + 1],
                   lz = series.box_edges[3 * row + 2];
      fmt::format_to(
          std::back_inserter(out),
          "      <Grid Name=\"snapshot_{0}\" GridType=\"Collection\" CollectionType=\"Spatial\">\n"
          "        <Time Value=\"{1:.17g}\"/>\n"
          "        <Grid Name=\"cell\" GridType=\"Uniform\">\n"
          "          <Topology TopologyType=\"Hexahedron\" NumberOfElements=\"1\">\n"
          "            <DataItem Dimensions=\"1 8\" NumberType=\"Int\" Format=\"XML\">0 1 2 3 4 5 6 7</DataItem>\n"
          "          </Topology>\n"
          "          <Geometry GeometryType=\"XYZ\">\n"
          "            <DataItem Dimensions=\"8 3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">"
          "0 0 0 {2:.17g} 0 0 {2:.17g} {3:.17g} 0 0 {3:.17g} 0 "
          "0 0 {4:.17g} {2:.17g} 0 {4:.17g} {2:.17g} {3:.17g} {4:.17g} 0 {3:.17g} {4:.17g}</DataItem>\n"
          "          </Geometry>\n"
          "        </Grid>\n",
          row, time, lx, ly, lz);
    }
    fmt::format_to(std::back_inserter(out),
                   "      <Grid Name=\"snapshot_{}_step_{}\" GridType=\"Uniform\">\n"
                   "        <Time Value=\"{:.17g}\"/>\n"
                   "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\">\n"
                   "          ",
                   row, series.steps[row], time, series.particles);
    // Connectivity = particle ids 0..N-1: without it the Xdmf3 readers make points but no cells.
    append_row_item(out, series, series.id_dataset, row, 0, "Int");
    out += "        </Topology>\n        <Geometry GeometryType=\"XYZ\">\n          ";
    append_row_item(out, series, series.position_dataset, row, 3, "Float");
    out +=
        "        </Geometry>\n        <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">\n          ";
    append_row_item(out, series, series.radius_dataset, row, 0, "Float");
    out +=
        "        </Attribute>\n        <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n        "
        "  ";
    append_row_item(out, series, series.velocity_dataset, row, 3, "Float");
    out += "        </Attribute>\n      </Grid>\n";
    if (cell) out += "      </Grid>\n";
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
    throw OutputFileError(
        fmt::format("{}: cannot rename {} to it: {}", path.string(), temporary.string(), error.message()));
}

}  // namespace triax
