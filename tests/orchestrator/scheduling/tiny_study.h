#pragma once
// The smallest study the runner tests run end to end: loose samples of 160 spheres at draft
// fidelity, sheared to 5% (a row every 0.05% of strain), in well under a second a test.
#include <string>
#include <string_view>

#include <fmt/format.h>

namespace triax::test {

/// The study file of study `name` whose [matrix] table holds `matrix` (TOML lines).
inline std::string tiny_study_toml(std::string_view name, std::string_view matrix) {
  return fmt::format(R"(name = "{}"
[base]
seed = 3
density = "loose"
[base.fidelity]
preset = "draft"
particle_count = 160
final_axial_strain = 0.05
first_compression_min_steps = 1000
first_compression_max_steps = 20000
equilibration_steps = 500
[base.protocol]
record_interval = 200
shear_record_strain = 0.0005
[matrix]
{}
)",
                     name, matrix);
}

}  // namespace triax::test
