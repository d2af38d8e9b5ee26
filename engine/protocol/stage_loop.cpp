#include "engine/protocol/stage_loop.h"

namespace triax {

const char* stage_name(StageId stage) {
  switch (stage) {
    case StageId::generation:
      return "generation";
    case StageId::first_compression:
      return "compression to 10 kPa";
    case StageId::compression_to_bonding:
      return "compression to 80 kPa";
    case StageId::bonding:
      return "bonding";
    case StageId::compression_to_confinement:
      return "compression to confinement";
    case StageId::shear:
      return "shear";
  }
  return "?";
}

}  // namespace triax
