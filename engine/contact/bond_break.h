#pragma once
// A bond that broke (docs/model.md#cement-bond accounting): the law reports its forces and overlap,
// the loop adds the step and the particles, the stage loop the axial strain, and the case output
// stores it as a row of /bonds/breaks.
#include <cstdint>

namespace triax {

struct BondBreak {
  std::int64_t step = 0;        ///< step at which it broke
  double time = 0.0;            ///< step · Δt, s
  double axial_strain = 0.0;    ///< true axial strain εa when it broke (0 before the shear)
  std::int64_t particle_i = 0;  ///< particle indices in the original (packing) order, as in the snapshots' rows
  std::int64_t particle_j = 0;
  double normal_force = 0.0;      ///< elastic Fn at the break, N (negative: tension)
  double tangential_force = 0.0;  ///< |Ft| at the break, N
  double overlap = 0.0;           ///< α at the break, m (negative)
};

}  // namespace triax
