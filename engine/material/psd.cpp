#include "engine/material/psd.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

namespace triax {

ParticleSizeDistribution ParticleSizeDistribution::reference() {
  return {{{0.15e-3, 614},
           {0.18e-3, 911},
           {0.20e-3, 783},
           {0.22e-3, 811},
           {0.25e-3, 1027},
           {0.275e-3, 583},
           {0.30e-3, 318},
           {0.355e-3, 159}}};
}

std::int64_t ParticleSizeDistribution::total_count() const {
  std::int64_t total = 0;
  for (const auto& c : classes) total += c.count;
  return total;
}

std::vector<std::int64_t> ParticleSizeDistribution::scaled_counts(std::int64_t particles) const {
  const std::int64_t total = total_count();
  std::vector<std::int64_t> counts(classes.size(), 0);
  if (total <= 0 || particles <= 0) return counts;
  std::vector<std::pair<double, std::size_t>> remainders;
  std::int64_t assigned = 0;
  for (std::size_t k = 0; k < classes.size(); ++k) {
    const double exact =
        static_cast<double>(classes[k].count) * static_cast<double>(particles) / static_cast<double>(total);
    counts[k] = static_cast<std::int64_t>(std::floor(exact));
    assigned += counts[k];
    remainders.push_back({exact - std::floor(exact), k});
  }
  // Largest remainders first; ties by class order so the result is deterministic.
  std::stable_sort(remainders.begin(), remainders.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t r = 0; assigned < particles; ++r, ++assigned) ++counts[remainders[r % remainders.size()].second];
  return counts;
}

double ParticleSizeDistribution::min_diameter() const {
  double d = classes.empty() ? 0.0 : classes.front().diameter;
  for (const auto& c : classes) d = std::min(d, c.diameter);
  return d;
}

double ParticleSizeDistribution::max_diameter() const {
  double d = 0.0;
  for (const auto& c : classes) d = std::max(d, c.diameter);
  return d;
}

double ParticleSizeDistribution::mean_diameter() const {
  double sum = 0.0;
  for (const auto& c : classes) sum += c.diameter * static_cast<double>(c.count);
  return total_count() > 0 ? sum / static_cast<double>(total_count()) : 0.0;
}

double ParticleSizeDistribution::solid_volume() const {
  double v = 0.0;
  for (const auto& c : classes)
    v += std::numbers::pi / 6.0 * c.diameter * c.diameter * c.diameter * static_cast<double>(c.count);
  return v;
}

}  // namespace triax
