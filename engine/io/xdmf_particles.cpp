#include "engine/io/xdmf_particles.h"

#include <algorithm>
#include <fstream>
#include <stdexcept>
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

/// The first `count` items of one row of a padded [snapshots][width][components] dataset.
std::string pair_row_item(const XdmfParticleSeries& series, const std::string& dataset, std::size_t row,
                          std::size_t count, std::size_t width, std::size_t components, std::string_view number_type,
                          int precision) {
  const std::string selection =
      fmt::format("{} 0 0:1 1 1:1 {} {}:{} {} {}", row, count, components, series.steps.size(), width, components);
  return fmt::format("<DataItem Dimensions=\"{} {}\" NumberType=\"{}\" Precision=\"{}\" Format=\"HDF\">{}</DataItem>\n",
                     count, components, number_type, precision,
                     xml_escaped(series.hdf5_file + ":" + dataset + "|" + selection));
}

/// An inline item of `components` zeros: the attributes of a row's placeholder segment.
std::string zeros_item(std::size_t components, std::string_view number_type, int precision) {
  std::string zeros;
  for (std::size_t k = 0; k < components; ++k) zeros += k ? " 0" : "0";
  return fmt::format("<DataItem Dimensions=\"1 {}\" NumberType=\"{}\" Precision=\"{}\" Format=\"XML\">{}</DataItem>\n",
                     components, number_type, precision, zeros);
}

double time_of(const XdmfParticleSeries& series, std::size_t row) {
  return series.time_values.size() == series.steps.size() ? series.time_values[row] : series.times[row];
}

std::string document_head(std::string_view name) {
  return fmt::format(
      "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n"
      "<Xdmf Version=\"3.0\">\n"
      "  <Domain>\n"
      "    <Grid Name=\"{}\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
      name);
}

constexpr std::string_view kDocumentTail = "    </Grid>\n  </Domain>\n</Xdmf>\n";

}  // namespace

std::string particle_series_xdmf(const XdmfParticleSeries& series) {
  std::string out = document_head("particles");
  for (std::size_t row = 0; row < series.steps.size(); ++row) {
    fmt::format_to(std::back_inserter(out),
                   "      <Grid Name=\"snapshot_{}_step_{}\" GridType=\"Uniform\">\n"
                   "        <Time Value=\"{:.17g}\"/>\n"
                   "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\">\n"
                   "          ",
                   row, series.steps[row], time_of(series, row), series.particles);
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
  }
  out += kDocumentTail;
  return out;
}

std::string cell_series_xdmf(const XdmfParticleSeries& series, std::span<const double> box_edges) {
  if (box_edges.size() != 3 * series.steps.size())
    throw std::invalid_argument(fmt::format("cell_series_xdmf: {} edge values for {} snapshots (3 per snapshot)",
                                            box_edges.size(), series.steps.size()));
  std::string out = document_head("cell");
  for (std::size_t row = 0; row < series.steps.size(); ++row) {
    const double lx = box_edges[3 * row], ly = box_edges[3 * row + 1], lz = box_edges[3 * row + 2];
    fmt::format_to(
        std::back_inserter(out),
        "      <Grid Name=\"cell_{0}_step_{1}\" GridType=\"Uniform\">\n"
        "        <Time Value=\"{2:.17g}\"/>\n"
        "        <Topology TopologyType=\"Hexahedron\" NumberOfElements=\"1\">\n"
        "          <DataItem Dimensions=\"1 8\" NumberType=\"Int\" Format=\"XML\">0 1 2 3 4 5 6 7</DataItem>\n"
        "        </Topology>\n"
        "        <Geometry GeometryType=\"XYZ\">\n"
        "          <DataItem Dimensions=\"8 3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">"
        "0 0 0 {3:.17g} 0 0 {3:.17g} {4:.17g} 0 0 {4:.17g} 0 "
        "0 0 {5:.17g} {3:.17g} 0 {5:.17g} {3:.17g} {4:.17g} {5:.17g} 0 {4:.17g} {5:.17g}</DataItem>\n"
        "        </Geometry>\n"
        "      </Grid>\n",
        row, series.steps[row], time_of(series, row), lx, ly, lz);
  }
  out += kDocumentTail;
  return out;
}

std::string pair_series_xdmf(const XdmfParticleSeries& series, std::string_view name, const XdmfPairSeries& pairs) {
  if (pairs.counts.size() != series.steps.size())
    throw std::invalid_argument(
        fmt::format("pair_series_xdmf: {} pair counts for {} snapshots", pairs.counts.size(), series.steps.size()));
  std::string out = document_head(name);
  for (std::size_t row = 0; row < series.steps.size(); ++row) {
    const auto count = static_cast<std::size_t>(std::max<std::int64_t>(pairs.counts[row], 0));
    const bool placeholder = count == 0;
    fmt::format_to(std::back_inserter(out),
                   "      <Grid Name=\"{}_{}_step_{}\" GridType=\"Uniform\">\n"
                   "        <Time Value=\"{:.17g}\"/>\n"
                   "        <Topology TopologyType=\"Polyline\" NumberOfElements=\"{}\" NodesPerElement=\"2\">\n"
                   "          {}"
                   "        </Topology>\n"
                   "        <Geometry GeometryType=\"XYZ\">\n          ",
                   name, row, series.steps[row], time_of(series, row), placeholder ? 1 : count,
                   placeholder
                       ? std::string("<DataItem Dimensions=\"1 2\" NumberType=\"Int\" Format=\"XML\">0 0</DataItem>\n")
                       : pair_row_item(series, pairs.dataset, row, count, pairs.width, 2, "Int", 8));
    append_row_item(out, series, series.position_dataset, row, 3, "Float");
    out += "        </Geometry>\n";
    // The second particle's periodic image: non-zero where the pair crosses the cell's boundary,
    // whose segment between the two wrapped positions spans the cell instead.
    if (!pairs.image_dataset.empty())
      fmt::format_to(std::back_inserter(out),
                     "        <Attribute Name=\"image\" AttributeType=\"Vector\" Center=\"Cell\">\n          {}"
                     "        </Attribute>\n",
                     placeholder ? zeros_item(3, "Int", 4)
                                 : pair_row_item(series, pairs.image_dataset, row, count, pairs.width, 3, "Int", 4));
    for (const auto& [vector_name, dataset] : pairs.vectors)
      fmt::format_to(std::back_inserter(out),
                     "        <Attribute Name=\"{}\" AttributeType=\"Vector\" Center=\"Cell\">\n          {}"
                     "        </Attribute>\n",
                     xml_escaped(vector_name),
                     placeholder ? zeros_item(3, "Float", 8)
                                 : pair_row_item(series, dataset, row, count, pairs.width, 3, "Float", 8));
    out += "      </Grid>\n";
  }
  out += kDocumentTail;
  return out;
}

void write_xdmf_file(const std::string& document, const std::filesystem::path& path) {
  std::filesystem::path temporary = path;
  temporary += ".tmp";
  {
    std::ofstream file(temporary, std::ios::binary | std::ios::trunc);
    file << document;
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
