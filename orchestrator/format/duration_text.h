#pragma once
// The one way Triax writes a duration for people (estimates, ETAs, waits).
#include <string>

namespace triax {

/// "0.53 s" below 10 s, "42 s" below 2 min, "17 min" below 2 h, "3.4 h" above; "?" for a
/// negative, infinite or NaN duration.
std::string duration_text(double seconds);

}  // namespace triax
