#include "orchestrator/fitting/fidelity_trade.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <tuple>

#include <fmt/format.h>

#include "engine/protocol/fidelity_presets.h"
#include "orchestrator/format/json_writer.h"

namespace triax::fitting {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

/// A test's place in the matrix, without its seed and preset.
using Cell = std::tuple<std::string, double, double>;  // density, σc (Pa), Γ (J/m²)

struct Derived {
  std::map<std::string, double> phi_deg;                        ///< by density
  std::map<std::pair<std::string, double>, double> c_prime_pa;  ///< by (density, Γ)
  std::map<double, double> lambda;                              ///< pooled, by Γ
};

Derived derive(const std::vector<CaseResult>& cases) {
  const StudyAnalysis analysis = analyse_cases(cases);
  Derived out;
  for (const FitRecord& fit : analysis.fits.at(kMohrCoulombFixedPhi)) {
    if (!fit.value) continue;
    if (fit.parameter == "phi_deg" && !fit.bond_strength) out.phi_deg[fit.density] = *fit.value;
    if (fit.parameter == "c_prime_pa" && fit.bond_strength)
      out.c_prime_pa[{fit.density, *fit.bond_strength}] = *fit.value;
  }
  for (const FitRecord& fit : analysis.fits.at(kCriticalStateLine))
    if (fit.value && fit.parameter == "lambda" && fit.density == "pooled" && fit.bond_strength)
      out.lambda[*fit.bond_strength] = *fit.value;
  return out;
}

/// RMS of the finite values; NaN when there is none.
struct Rms {
  double sum2 = 0.0;
  std::int64_t n = 0;
  void add(double x) {
    if (std::isfinite(x)) sum2 += x * x, ++n;
  }
  [[nodiscard]] double value() const { return n > 0 ? std::sqrt(sum2 / static_cast<double>(n)) : nan; }
};

/// Sample standard deviation of the finite values; NaN below 2.
double sample_sd(const std::vector<double>& values) {
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (double v : values)
    if (std::isfinite(v)) sum += v, sum2 += v * v, ++n;
  if (n < 2) return nan;
  const double mean = sum / n;
  return std::sqrt(std::max(0.0, (sum2 - n * mean * mean) / (n - 1)));
}

/// The place of a variant's preset in the presets' order (a variant "paper, shear c = 0.3" is paper's).
int preset_rank(const std::string& variant) {
  const std::string preset = variant.substr(0, variant.find(','));
  for (std::size_t k = 0; k < kFidelityPresetNames.size(); ++k)
    if (kFidelityPresetNames[k] == preset) return static_cast<int>(k);
  return static_cast<int>(kFidelityPresetNames.size());
}

/// The curve's value at strain x by linear interpolation; NaN outside it.
double at_strain(const std::vector<std::pair<double, double>>& curve, double x) {
  if (curve.empty() || !(x >= curve.front().first && x <= curve.back().first)) return nan;
  const auto above = std::lower_bound(curve.begin(), curve.end(), x,
                                      [](const std::pair<double, double>& point, double s) { return point.first < s; });
  if (above->first == x) return above->second;
  const auto below = above - 1;
  const double t = (x - below->first) / (above->first - below->first);
  return below->second + t * (above->second - below->second);
}

/// The strains where the bond curves are compared.
double bond_curve_strain(int k) { return kBondCurveStrainStep * (k + 1); }

}  // namespace

std::vector<TradeCase> read_trade_cases(const ResultsStore& store, const std::string& study) {
  const QueryResult result = store.query(
      "SELECT n.label, c.density, c.bond_strength_j_m2, c.confining_pressure_pa, s.peak_sigma1_pa, s.peak_sigma3_pa, "
      "s.critical_p_pa, s.critical_void_ratio, c.fidelity, c.seed, c.particle_count, s.peak_q_pa, "
      "s.peak_axial_strain, n.wall_seconds, p.wall_seconds, "
      "(SELECT count(*) FROM nodes x WHERE x.depends_on = n.depends_on AND x.status = 'done'), "
      "coalesce(nullif(json_extract(n.parameters_json, '$.parameters.shear_time_step_factor'), 0), "
      "json_extract(n.parameters_json, '$.parameters.time_step_factor')), m.key, s.bonds_created, "
      "json_extract(n.parameters_json, '$.parameters.shear_strain_rate') "
      "FROM study_nodes m JOIN nodes n ON n.key = m.key JOIN cases c ON c.key = m.key "
      "JOIN case_summaries s ON s.key = m.key LEFT JOIN nodes p ON p.key = n.depends_on "
      "WHERE m.study = " +
      quoted_sql(study) + " ORDER BY m.position");
  std::vector<TradeCase> cases;
  for (const auto& r : result.rows) {
    TradeCase c;
    c.result = {r[0],
                r[1],
                number_or_nan(r[2]),
                number_or_nan(r[3]),
                number_or_nan(r[4]),
                number_or_nan(r[5]),
                number_or_nan(r[6]),
                number_or_nan(r[7])};
    c.preset = r[8];
    c.shear_time_step_factor = number_or_nan(r[16]);
    c.shear_strain_rate = number_or_nan(r[19]);
    c.seed = std::strtoll(r[9].c_str(), nullptr, 10);
    c.particles = std::strtoll(r[10].c_str(), nullptr, 10);
    c.peak_q_pa = number_or_nan(r[11]);
    c.peak_axial_strain = number_or_nan(r[12]);
    const double sharing = std::max(1.0, number_or_nan(r[15]));
    const double preparation = number_or_nan(r[14]);
    c.core_seconds = number_or_nan(r[13]) + (std::isfinite(preparation) ? preparation / sharing : 0.0);
    const double created = number_or_nan(r[18]);
    if (created > 0.0)
      for (const auto& point : store
                                   .query("SELECT axial_strain, bonds_intact FROM case_curves WHERE key = " +
                                          quoted_sql(r[17]) + " AND axial_strain IS NOT NULL ORDER BY row")
                                   .rows)
        c.intact_bonds.emplace_back(number_or_nan(point[0]), number_or_nan(point[1]) / created);
    cases.push_back(c);
  }
  name_paper_variants(cases);
  return cases;
}

void name_paper_variants(std::vector<TradeCase>& cases) {
  std::set<double> factors, rates;
  std::set<std::int64_t> counts;
  for (const TradeCase& c : cases)
    if (c.preset == "paper")
      factors.insert(c.shear_time_step_factor), rates.insert(c.shear_strain_rate), counts.insert(c.particles);
  for (TradeCase& c : cases) {
    if (c.preset != "paper") continue;
    PaperDepartures departures;
    if (c.shear_time_step_factor != *factors.begin()) departures.shear_time_step_factor = c.shear_time_step_factor;
    if (c.shear_strain_rate != *rates.begin()) departures.shear_strain_rate = c.shear_strain_rate;
    if (c.particles != *counts.rbegin()) departures.particle_count = c.particles;
    c.preset = paper_variant_name(departures);
  }
}

bool has_fidelity_trade(const std::vector<TradeCase>& cases) {
  std::set<std::string> presets;
  for (const TradeCase& c : cases) presets.insert(c.preset);
  return presets.count("paper") > 0 && presets.size() > 1;
}

std::vector<TradeRow> fidelity_trade(const std::vector<TradeCase>& cases) {
  // Group by (preset, seed): each group is one complete matrix, analysed like a study.
  std::map<std::string, std::map<std::int64_t, std::vector<const TradeCase*>>> groups;
  for (const TradeCase& c : cases) groups[c.preset][c.seed].push_back(&c);
  std::map<std::string, std::map<std::int64_t, Derived>> derived;
  std::map<std::string, std::map<std::int64_t, std::map<Cell, const TradeCase*>>> by_cell;
  for (const auto& [preset, seeds] : groups)
    for (const auto& [seed, members] : seeds) {
      std::vector<CaseResult> results;
      for (const TradeCase* c : members) {
        results.push_back(c->result);
        by_cell[preset][seed][{c->result.density, c->result.confining_pressure_pa, c->result.bond_strength_j_m2}] = c;
      }
      derived[preset][seed] = derive(results);
    }

  const std::vector<std::string> quantities = {
      "peak_q_relative", "peak_axial_strain",    "critical_void_ratio", "phi_deg", "c_prime_pa",
      "lambda",          "intact_bonds_fraction"};
  // The yardstick: seed scatter at paper fidelity.
  std::map<std::string, Rms> scatter;
  if (groups.count("paper")) {
    const auto& paper_cells = by_cell["paper"];
    std::set<Cell> cells;
    for (const auto& [seed, map] : paper_cells)
      for (const auto& [cell, c] : map) cells.insert(cell);
    for (const Cell& cell : cells) {
      std::vector<double> q, strain, e;
      for (const auto& [seed, map] : paper_cells)
        if (const auto at = map.find(cell); at != map.end())
          q.push_back(at->second->peak_q_pa), strain.push_back(at->second->peak_axial_strain),
              e.push_back(at->second->result.critical_void_ratio);
      double mean_q = 0.0;
      for (double v : q) mean_q += v / static_cast<double>(q.size());
      scatter["peak_q_relative"].add(sample_sd(q) / mean_q);
      scatter["peak_axial_strain"].add(sample_sd(strain));
      scatter["critical_void_ratio"].add(sample_sd(e));
      // The bond curve's scatter: at each strain the standard deviation over the seeds.
      Rms along;
      for (int k = 0; k < kBondCurveStrains; ++k) {
        std::vector<double> fraction;
        for (const auto& [seed, map] : paper_cells)
          if (const auto at = map.find(cell); at != map.end() && !at->second->intact_bonds.empty())
            fraction.push_back(at_strain(at->second->intact_bonds, bond_curve_strain(k)));
        along.add(sample_sd(fraction));
      }
      if (along.n > 0) scatter["intact_bonds_fraction"].add(along.value());
    }
    std::map<std::string, std::vector<double>> phi;
    std::map<std::pair<std::string, double>, std::vector<double>> cohesion;
    std::map<double, std::vector<double>> lambda;
    for (const auto& [seed, d] : derived["paper"]) {
      for (const auto& [density, v] : d.phi_deg) phi[density].push_back(v);
      for (const auto& [key, v] : d.c_prime_pa) cohesion[key].push_back(v);
      for (const auto& [gamma, v] : d.lambda) lambda[gamma].push_back(v);
    }
    for (const auto& [k, v] : phi) scatter["phi_deg"].add(sample_sd(v));
    for (const auto& [k, v] : cohesion) scatter["c_prime_pa"].add(sample_sd(v));
    for (const auto& [k, v] : lambda) scatter["lambda"].add(sample_sd(v));
  }

  std::vector<std::string> presets;
  for (const auto& [preset, seeds] : groups) presets.push_back(preset);
  std::sort(presets.begin(), presets.end(), [](const std::string& a, const std::string& b) {
    return preset_rank(a) < preset_rank(b) || (preset_rank(a) == preset_rank(b) && a < b);
  });
  std::vector<TradeRow> rows;
  for (const std::string& preset : presets) {
    double core = 0.0, particles = 0.0;
    std::int64_t count = 0;
    for (const TradeCase& c : cases)
      if (c.preset == preset) core += c.core_seconds, particles += static_cast<double>(c.particles), ++count;
    std::map<std::string, Rms> error;
    if (preset != "paper" && groups.count("paper")) {
      for (const auto& [seed, map] : by_cell[preset]) {
        const auto paper_seed = by_cell["paper"].find(seed);
        if (paper_seed == by_cell["paper"].end()) continue;
        for (const auto& [cell, c] : map) {
          const auto reference = paper_seed->second.find(cell);
          if (reference == paper_seed->second.end()) continue;
          const TradeCase& p = *reference->second;
          error["peak_q_relative"].add((c->peak_q_pa - p.peak_q_pa) / p.peak_q_pa);
          error["peak_axial_strain"].add(c->peak_axial_strain - p.peak_axial_strain);
          error["critical_void_ratio"].add(c->result.critical_void_ratio - p.result.critical_void_ratio);
          if (!c->intact_bonds.empty() && !p.intact_bonds.empty()) {
            Rms along;
            for (int k = 0; k < kBondCurveStrains; ++k)
              along.add(at_strain(c->intact_bonds, bond_curve_strain(k)) -
                        at_strain(p.intact_bonds, bond_curve_strain(k)));
            if (along.n > 0) error["intact_bonds_fraction"].add(along.value());
          }
        }
        const auto reference = derived["paper"].find(seed);
        if (reference == derived["paper"].end()) continue;
        const Derived& mine = derived[preset][seed];
        for (const auto& [density, v] : mine.phi_deg)
          if (reference->second.phi_deg.count(density)) error["phi_deg"].add(v - reference->second.phi_deg.at(density));
        for (const auto& [key, v] : mine.c_prime_pa)
          if (reference->second.c_prime_pa.count(key))
            error["c_prime_pa"].add(v - reference->second.c_prime_pa.at(key));
        for (const auto& [gamma, v] : mine.lambda)
          if (reference->second.lambda.count(gamma)) error["lambda"].add(v - reference->second.lambda.at(gamma));
      }
    }
    for (const std::string& quantity : quantities) {
      TradeRow row;
      row.preset = preset;
      row.quantity = quantity;
      row.error_rms = preset == "paper" ? 0.0 : error[quantity].value();
      row.matched = preset == "paper" ? 0 : error[quantity].n;
      row.seed_scatter_rms = scatter[quantity].value();
      row.core_seconds_per_case = count > 0 ? core / static_cast<double>(count) : nan;
      row.particles = count > 0 ? particles / static_cast<double>(count) : nan;
      rows.push_back(row);
    }
  }
  return rows;
}

std::vector<FitRecord> trade_fit_records(const std::vector<TradeRow>& rows) {
  std::vector<FitRecord> records;
  for (const TradeRow& row : rows) {
    FitRecord record;
    record.density = "pooled";
    record.parameter = row.quantity;
    if (std::isfinite(row.error_rms)) record.value = row.error_rms;
    record.n = row.matched;
    record.details_json = json::Writer()
                              .begin_object()
                              .field("preset", row.preset)
                              .field("seed_scatter_at_paper", row.seed_scatter_rms)
                              .field("core_seconds_per_case", row.core_seconds_per_case)
                              .field("particles", row.particles)
                              .end_object()
                              .text();
    records.push_back(record);
  }
  return records;
}

}  // namespace triax::fitting
