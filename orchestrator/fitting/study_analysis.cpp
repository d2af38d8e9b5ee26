#include "orchestrator/fitting/study_analysis.h"
#include "engine/protocol/canonical_text.h"

#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <set>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "orchestrator/format/json_writer.h"

namespace triax::fitting {
namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

std::optional<double> stored(double value) {
  return std::isfinite(value) ? std::optional<double>(value) : std::nullopt;
}

std::string gamma_text(double gamma) { return fmt::format("Γ = {:g} J/m²", gamma); }

std::string correlation_coefficients_json(const CorrelationFit& fit, const std::string& value_unit) {
  json::Writer out;
  out.begin_object().field("value_unit", value_unit);
  for (std::size_t i = 0; i < fit.coefficients.size(); ++i)
    out.field(fit.coefficient_names[i], fit.coefficients[i])
        .field(fit.coefficient_names[i] + "_standard_error", fit.standard_errors[i]);
  return out.end_object().text();
}

std::string correlation_quality_json(const CorrelationFit& fit) {
  return json::Writer()
      .begin_object()
      .field("criterion", "AICc")
      .field("aicc", fit.aicc)
      .field("sse", fit.sse)
      .field("r_squared", fit.r_squared)
      .field("residual_sd", fit.residual_standard_deviation)
      .field("n", fit.n)
      .field("gamma_min_j_m2", fit.gamma_min)
      .field("gamma_max_j_m2", fit.gamma_max)
      .end_object()
      .text();
}

/// Fits every candidate form of `kind` for one density and appends the rows (the best by AICc chosen).
void add_correlations(StudyAnalysis& analysis, const std::string& kind, const std::string& density,
                      const std::vector<double>& gamma, const std::vector<double>& value,
                      const std::vector<CorrelationForm>& forms, const std::string& value_unit) {
  try {
    const std::vector<CorrelationFit> fits = fit_correlation_candidates(gamma, value, forms);
    for (std::size_t i = 0; i < fits.size(); ++i)
      analysis.correlations[kind].push_back({density, to_string(fits[i].form),
                                             correlation_coefficients_json(fits[i], value_unit),
                                             correlation_quality_json(fits[i]), i == 0});
    if (!std::isfinite(fits[0].aicc))
      analysis.notes.push_back(
          fmt::format("{} {}: {} points are too few for AICc; kept the simplest form ({}), "
                      "which passes exactly through them",
                      kind, density, gamma.size(), to_string(fits[0].form)));
  } catch (const FitError& e) {
    analysis.notes.push_back(fmt::format("{} {}: not fitted: {}", kind, density, e.what()));
  }
}

}  // namespace

std::string quoted_sql(const std::string& text) {
  std::string out = "'";
  for (const char c : text) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

double number_or_nan(const std::string& text) { return text.empty() ? nan : std::strtod(text.c_str(), nullptr); }

std::vector<std::string> studies_in(const ResultsStore& store) {
  std::vector<std::string> names;
  for (const auto& row : store.query("SELECT name FROM studies ORDER BY name").rows) names.push_back(row[0]);
  return names;
}

namespace {

/// The key=value lines of a node's canonical text ({"canonical": "..."}, docs/database.md); the
/// repeated psd lines are joined into one value.
std::map<std::string, std::string> canonical_parameters(const std::string& parameters_json) {
  std::map<std::string, std::string> out;
  const std::string marker = "\"canonical\": \"";
  const std::size_t at = parameters_json.find(marker);
  if (at == std::string::npos) return out;
  std::string text;
  for (std::size_t k = at + marker.size(); k < parameters_json.size() && parameters_json[k] != '"'; ++k) {
    if (parameters_json[k] == '\\' && k + 1 < parameters_json.size()) {
      ++k;
      text += parameters_json[k] == 'n' ? '\n' : parameters_json[k];
    } else {
      text += parameters_json[k];
    }
  }
  for (const auto& [key, value] : canonical_entries(text)) {
    std::string& joined = out[key];
    joined += (joined.empty() ? "" : ",") + value;
  }
  return out;
}

/// Whether the study asks for critical states: its [analysis] outputs (default: yes).
bool study_asks_critical_state(const ResultsStore& store, const std::string& study) {
  const QueryResult found = store.query("SELECT definition_text FROM studies WHERE name = " + quoted_sql(study));
  if (found.rows.empty()) return true;
  toml::table document;
  try {
    document = toml::parse(found.rows[0][0]);
  } catch (const toml::parse_error&) {
    return true;  // not a study file (a database made by hand): no outputs to go by
  }
  const toml::array* outputs = document["analysis"]["outputs"].as_array();
  if (!outputs) return true;
  for (const toml::node& output : *outputs)
    if (output.value<std::string>() == std::string("critical_state")) return true;
  return false;
}

std::map<std::string, std::vector<CurvePoint>> shear_curves(const ResultsStore& store, const std::string& study) {
  std::map<std::string, std::vector<CurvePoint>> curves;
  const QueryResult rows = store.query(
      "SELECT k.key, k.axial_strain, k.q_pa FROM study_nodes m JOIN case_curves k ON k.key = m.key WHERE m.study = " +
      quoted_sql(study) + " ORDER BY k.key, k.row");
  for (const auto& row : rows.rows) curves[row[0]].push_back({number_or_nan(row[1]), number_or_nan(row[2])});
  return curves;
}

/// Keys of the canonical text that vary between cases of one density, besides Γ and σc: the
/// axes the fits must not pool over.
std::vector<std::string> pooling_axes(const std::vector<std::map<std::string, std::string>>& parameters,
                                      const std::vector<CaseResult>& cases) {
  std::map<std::string, std::map<std::string, std::set<std::string>>> values;  // key → density → values
  for (std::size_t k = 0; k < cases.size(); ++k)
    for (const auto& [name, value] : parameters[k]) values[name][cases[k].density].insert(value);
  std::vector<std::string> axes;
  for (const auto& [name, by_density] : values) {
    if (name == "bond_strength" || name == "confining_pressure" || name == "density") continue;
    for (const auto& [density, distinct] : by_density)
      if (distinct.size() > 1) {
        axes.push_back(name);
        break;
      }
  }
  return axes;
}

}  // namespace

std::vector<CaseResult> read_case_results(const ResultsStore& store, const std::string& study) {
  const QueryResult result = store.query(
      "SELECT n.label, c.density, c.bond_strength_j_m2, c.confining_pressure_pa, s.peak_sigma1_pa, "
      "s.peak_sigma3_pa, s.critical_p_pa, s.critical_void_ratio, m.key, n.parameters_json, s.peak_q_pa, "
      "s.peak_axial_strain, s.critical_q_pa, s.critical_q_slope_pa, s.critical_e_slope "
      "FROM study_nodes m JOIN nodes n ON n.key = m.key JOIN cases c ON c.key = m.key "
      "JOIN case_summaries s ON s.key = m.key WHERE m.study = " +
      quoted_sql(study) + " ORDER BY c.density, c.bond_strength_j_m2, c.confining_pressure_pa");
  const bool critical_asked = study_asks_critical_state(store, study);
  const std::map<std::string, std::vector<CurvePoint>> curves = shear_curves(store, study);
  std::vector<CaseResult> cases;
  std::vector<std::map<std::string, std::string>> parameters;
  for (const auto& row : result.rows) {
    CaseResult c{row[0],
                 row[1],
                 number_or_nan(row[2]),
                 number_or_nan(row[3]),
                 number_or_nan(row[4]),
                 number_or_nan(row[5]),
                 number_or_nan(row[6]),
                 number_or_nan(row[7])};
    c.key = row[8];
    parameters.push_back(canonical_parameters(row[9]));
    const auto& p = parameters.back();
    CaseEvidence evidence;
    evidence.critical_state_asked = critical_asked;
    evidence.final_axial_strain = p.count("final_axial_strain") ? number_or_nan(p.at("final_axial_strain")) : nan;
    evidence.record_strain = p.count("shear_record_strain") ? number_or_nan(p.at("shear_record_strain")) : 0.0;
    evidence.peak_q_pa = number_or_nan(row[10]);
    evidence.peak_axial_strain = number_or_nan(row[11]);
    evidence.critical_q_pa = number_or_nan(row[12]);
    evidence.critical_q_slope_pa = number_or_nan(row[13]);
    evidence.critical_e_slope = number_or_nan(row[14]);
    if (const auto curve = curves.find(c.key); curve != curves.end()) evidence.curve = curve->second;
    c.warnings = judge_case(evidence);
    if (invalidated(c.warnings, "peak")) c.peak_sigma1_pa = c.peak_sigma3_pa = nan;
    if (invalidated(c.warnings, "critical_state")) c.critical_p_pa = c.critical_void_ratio = nan;
    cases.push_back(c);
  }
  const std::vector<std::string> axes = pooling_axes(parameters, cases);
  for (std::size_t k = 0; k < cases.size(); ++k)
    for (const std::string& axis : axes)
      cases[k].group += (cases[k].group.empty() ? "" : ", ") + axis + "=" +
                        (parameters[k].count(axis) ? parameters[k].at(axis) : std::string("?"));
  return cases;
}

namespace {

/// `details` (a JSON object) with the group's name first, when there is one.
std::string with_group(const std::string& details, const std::string& group) {
  if (group.empty()) return details;
  const std::string tag = "\"group\": " + json::quoted(group);
  return details.size() <= 2 ? "{" + tag + "}" : "{" + tag + ", " + details.substr(1);
}

std::string group_text(const std::string& group) { return group.empty() ? "" : " [" + group + "]"; }

std::vector<double> confining_pressures(const std::vector<CaseResult>& group) {
  std::vector<double> pressures;
  for (const CaseResult& c : group) pressures.push_back(c.confining_pressure_pa);
  return pressures;
}

using ByGamma = std::map<double, std::vector<CaseResult>>;

/// One group's fits (cases that differ only in density, Γ and σc), appended to `analysis`.
class GroupAnalysis {
 public:
  GroupAnalysis(StudyAnalysis& analysis, std::string group) : analysis_(analysis), group_(std::move(group)) {}

  void run(const std::vector<CaseResult>& cases) {
    std::map<std::string, ByGamma> by_density;
    std::set<double> gammas;
    for (const CaseResult& c : cases)
      by_density[c.density][c.bond_strength_j_m2].push_back(c), gammas.insert(c.bond_strength_j_m2);
    for (const auto& [density, by_gamma] : by_density) {
      const std::vector<MohrCoulombFit> envelopes = mohr_coulomb_envelopes(density, by_gamma);
      if (!envelopes.empty()) cohesion_with_density_phi(density, by_gamma, envelopes);
    }
    for (const double gamma : gammas) critical_state_lines(gamma, by_density);
    for (const auto& [density, points] : lambda_of_)
      correlations(kLambdaOfGamma, density, points.first, points.second, critical_state_forms(), "1");
    for (const auto& [density, points] : e1_of_)
      correlations(kE1OfGamma, density, points.first, points.second, critical_state_forms(), "1");
  }

 private:
  void note(const std::string& text) { analysis_.notes.push_back(text + group_text(group_)); }

  void store_fit(const char* kind, FitRecord record) {
    record.details_json = with_group(record.details_json, group_);
    analysis_.fits[kind].push_back(std::move(record));
  }

  void correlations(const std::string& kind, const std::string& density, const std::vector<double>& gamma,
                    const std::vector<double>& value, const std::vector<CorrelationForm>& forms,
                    const std::string& value_unit) {
    const std::size_t before = analysis_.correlations[kind].size();
    const std::size_t notes_before = analysis_.notes.size();
    add_correlations(analysis_, kind, density, gamma, value, forms, value_unit);
    for (std::size_t k = before; k < analysis_.correlations[kind].size(); ++k)
      analysis_.correlations[kind][k].quality_json = with_group(analysis_.correlations[kind][k].quality_json, group_);
    for (std::size_t k = notes_before; k < analysis_.notes.size(); ++k) analysis_.notes[k] += group_text(group_);
  }

  /// Mohr–Coulomb per Γ over the valid peaks of the pressures.
  std::vector<MohrCoulombFit> mohr_coulomb_envelopes(const std::string& density, const ByGamma& by_gamma) {
    std::vector<MohrCoulombFit> envelopes;
    for (const auto& [gamma, group] : by_gamma) {
      std::vector<PeakState> peaks;
      std::size_t refused = 0;
      for (const CaseResult& c : group)
        if (std::isfinite(c.peak_sigma1_pa) && std::isfinite(c.peak_sigma3_pa))
          peaks.push_back({c.peak_sigma1_pa, c.peak_sigma3_pa});
        else
          ++refused;
      if (refused > 0)
        note(fmt::format("mohr_coulomb {} {}: {} of {} peaks refused by the validity rules (case_warnings)", density,
                         gamma_text(gamma), refused, group.size()));
      try {
        const MohrCoulombFit fit = fit_mohr_coulomb(peaks);
        envelopes.push_back(fit);
        const bool exact = fit.n == 2;
        const std::string details = json::Writer()
                                        .begin_object()
                                        .field("exact", exact)
                                        .field("confining_pressures_pa", confining_pressures(group))
                                        .end_object()
                                        .text();
        const auto r_squared = exact ? std::nullopt : stored(fit.r_squared);
        store_fit(kMohrCoulomb, {density, gamma, "phi_deg", fit.phi_deg, stored(fit.phi_standard_error_deg), r_squared,
                                 fit.n, details});
        store_fit(kMohrCoulomb,
                  {density, gamma, "c_pa", fit.c_pa, stored(fit.c_standard_error_pa), r_squared, fit.n, details});
        if (exact)
          note(
              fmt::format("mohr_coulomb {} {}: only 2 pressures: the line is exact (R² = 1 by construction), stored "
                          "without standard errors or R²",
                          density, gamma_text(gamma)));
      } catch (const FitError& e) {
        note(fmt::format("mohr_coulomb {} {}: not fitted: {}", density, gamma_text(gamma), e.what()));
      }
    }
    return envelopes;
  }

  /// The density's φ (mean over Γ), c' per Γ with it, and c'(Γ).
  void cohesion_with_density_phi(const std::string& density, const ByGamma& by_gamma,
                                 const std::vector<MohrCoulombFit>& envelopes) {
    const Average phi = average_friction_angle(envelopes);
    store_fit(kMohrCoulombFixedPhi,
              {density, std::nullopt, "phi_deg", phi.value, stored(phi.standard_error), std::nullopt, phi.n,
               json::Writer()
                   .begin_object()
                   .field("averaged_over", "bond strengths")
                   .field("count", phi.n)
                   .end_object()
                   .text()});
    std::vector<double> gammas, cohesions;
    for (const auto& [gamma, group] : by_gamma) {
      std::vector<PeakState> peaks;
      for (const CaseResult& c : group)
        if (std::isfinite(c.peak_sigma1_pa) && std::isfinite(c.peak_sigma3_pa))
          peaks.push_back({c.peak_sigma1_pa, c.peak_sigma3_pa});
      try {
        const Average cohesion = mean_cohesion_with_fixed_friction(peaks, phi.value);
        store_fit(kMohrCoulombFixedPhi,
                  {density, gamma, "c_prime_pa", cohesion.value, stored(cohesion.standard_error), std::nullopt,
                   cohesion.n, json::Writer().begin_object().field("phi_deg", phi.value).end_object().text()});
        gammas.push_back(gamma);
        cohesions.push_back(cohesion.value);
      } catch (const FitError& e) {
        note(fmt::format("mohr_coulomb_fixed_phi {} {}: not computed: {}", density, gamma_text(gamma), e.what()));
      }
    }
    correlations(kCohesionOfGamma, density, gammas, cohesions, cohesion_forms(), "Pa");
  }

  /// One critical state line's rows; nothing (and a note) when it cannot be fitted.
  std::optional<CriticalStateLine> critical_state_line(double gamma, const std::string& density,
                                                       const std::vector<CriticalState>& states,
                                                       const std::function<void(json::Writer&)>& more_details) {
    try {
      const CriticalStateLine line = fit_critical_state_line(states);
      const bool exact = line.n == 2;
      json::Writer details_json;
      details_json.begin_object().field("exact", exact);
      if (more_details) more_details(details_json);
      const std::string details = details_json.end_object().text();
      const auto r_squared = exact ? std::nullopt : stored(line.r_squared);
      store_fit(kCriticalStateLine,
                {density, gamma, "e1", line.e1, stored(line.e1_standard_error), r_squared, line.n, details});
      store_fit(kCriticalStateLine, {density, gamma, "lambda", line.lambda, stored(line.lambda_standard_error),
                                     r_squared, line.n, details});
      lambda_of_[density].first.push_back(gamma), lambda_of_[density].second.push_back(line.lambda);
      e1_of_[density].first.push_back(gamma), e1_of_[density].second.push_back(line.e1);
      if (exact)
        note(fmt::format("critical_state_line {} {}: 2 points only: exact, no standard errors", density,
                         gamma_text(gamma)));
      return line;
    } catch (const FitError& e) {
      note(fmt::format("critical_state_line {} {}: not fitted: {}", density, gamma_text(gamma), e.what()));
      return std::nullopt;
    }
  }

  /// Critical state lines at one Γ: each density alone, and both pooled with the F-test of one line.
  void critical_state_lines(double gamma, const std::map<std::string, ByGamma>& by_density) {
    std::vector<CriticalState> pooled_states;
    std::vector<CriticalStateLine> separate;
    bool every_density_fitted = true;
    std::size_t densities_with_states = 0;
    for (const auto& [density, by_gamma] : by_density) {
      const auto found = by_gamma.find(gamma);
      if (found == by_gamma.end()) continue;
      // A case without a valid critical state (none asked, stopped early, a spike, not
      // stationary: case_warnings) is left out of the lines, and the notes say so.
      std::vector<CriticalState> states;
      for (const CaseResult& c : found->second)
        if (std::isfinite(c.critical_p_pa) && std::isfinite(c.critical_void_ratio))
          states.push_back({c.critical_p_pa, c.critical_void_ratio});
      const std::size_t without = found->second.size() - states.size();
      if (without > 0)
        note(fmt::format("critical_state_line {} {}: {} of {} cases have no valid critical state (case_warnings): {}",
                         density, gamma_text(gamma), without, found->second.size(),
                         states.empty() ? "no line" : fmt::format("fitted on the other {}", states.size())));
      if (states.empty()) continue;
      ++densities_with_states;
      pooled_states.insert(pooled_states.end(), states.begin(), states.end());
      const auto line = critical_state_line(gamma, density, states, nullptr);
      if (line)
        separate.push_back(*line);
      else
        every_density_fitted = false;
    }
    if (densities_with_states < 2) return;  // a pooled line needs two densities with critical states
    std::function<void(json::Writer&)> test_details;
    if (!every_density_fitted) {
      test_details = [](json::Writer& w) {
        w.field("one_line_test", "not computed: a density has no line of its own");
      };
    } else {
      try {
        const CriticalStateLine pooled = fit_critical_state_line(pooled_states);
        const PooledLineTest test = test_pooled_line(pooled, separate);
        test_details = [test](json::Writer& w) {
          w.key("one_line_test")
              .begin_object()
              .field("f", test.f_statistic)
              .field("dof1", test.numerator_dof)
              .field("dof2", test.denominator_dof)
              .field("p_value", test.p_value)
              .end_object();
        };
      } catch (const FitError& e) {
        test_details = [why = fmt::format("not computed: {}", e.what())](json::Writer& w) {
          w.field("one_line_test", why);
        };
        note(fmt::format("critical_state_line {}: one-line F-test not computed: {}", gamma_text(gamma), e.what()));
      }
    }
    critical_state_line(gamma, "pooled", pooled_states, test_details);
  }

  StudyAnalysis& analysis_;
  std::string group_;
  std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> lambda_of_,
      e1_of_;  // density → (Γ, value)
};

}  // namespace

StudyAnalysis analyse_cases(const std::vector<CaseResult>& cases) {
  StudyAnalysis analysis;
  for (const char* kind : {kMohrCoulomb, kMohrCoulombFixedPhi, kCriticalStateLine}) analysis.fits[kind];
  for (const char* kind : {kCohesionOfGamma, kLambdaOfGamma, kE1OfGamma}) analysis.correlations[kind];
  std::map<std::string, std::vector<CaseResult>> groups;
  for (const CaseResult& c : cases) {
    groups[c.group].push_back(c);
    for (const CaseWarning& w : c.warnings)
      if (!c.key.empty()) analysis.case_warnings.push_back({c.key, "", w.affects, w.rule, w.invalidates, w.message});
  }
  if (groups.size() > 1) {
    std::string names;
    for (const auto& [group, members] : groups) names += (names.empty() ? "" : "; ") + group;
    analysis.notes.push_back(
        fmt::format("the study varies more than density, Γ and σc: each of {} groups is fitted on "
                    "its own, never pooled ({})",
                    groups.size(), names));
  }
  for (const auto& [group, members] : groups) GroupAnalysis(analysis, group).run(members);
  return analysis;
}

void store_analysis(ResultsStore& store, const std::string& study, const StudyAnalysis& analysis) {
  store.replace_analysis_warnings(study, analysis.case_warnings);
  for (const auto& [kind, rows] : analysis.fits) store.replace_fits(study, kind, rows);
  for (const auto& [kind, rows] : analysis.correlations) store.replace_correlations(study, kind, rows);
}

double json_number(const std::string& json_text, const std::string& key) {
  const std::string pattern = "\"" + key + "\":";
  const std::size_t at = json_text.find(pattern);
  if (at == std::string::npos) return nan;
  const char* start = json_text.c_str() + at + pattern.size();
  char* end = nullptr;
  const double value = std::strtod(start, &end);
  return end == start ? nan : value;
}

CorrelationFit correlation_from_record(const std::string& form, const std::string& coefficients_json,
                                       const std::string& quality_json) {
  CorrelationFit fit;
  bool known = false;
  for (const CorrelationForm candidate : cohesion_forms())
    if (form == to_string(candidate)) fit.form = candidate, known = true;
  if (!known) throw FitError(fmt::format("stored correlation has an unknown form '{}'", form));
  const std::vector<std::string> names =
      fit.form == CorrelationForm::linear      ? std::vector<std::string>{"a", "b"}
      : fit.form == CorrelationForm::quadratic ? std::vector<std::string>{"a", "b", "c"}
      : fit.form == CorrelationForm::power     ? std::vector<std::string>{"a", "b", "k"}
                                               : std::vector<std::string>{"a", "b", "gamma0_j_m2"};
  for (const std::string& name : names) {
    const double value = json_number(coefficients_json, name);
    if (!std::isfinite(value))
      throw FitError(fmt::format("stored {} correlation lacks coefficient '{}': {}", form, name, coefficients_json));
    fit.coefficient_names.push_back(name);
    fit.coefficients.push_back(value);
    fit.standard_errors.push_back(json_number(coefficients_json, name + "_standard_error"));
  }
  fit.sse = json_number(quality_json, "sse");
  fit.r_squared = json_number(quality_json, "r_squared");
  fit.aicc = json_number(quality_json, "aicc");
  fit.residual_standard_deviation = json_number(quality_json, "residual_sd");
  fit.n = static_cast<int>(json_number(quality_json, "n"));
  fit.gamma_min = json_number(quality_json, "gamma_min_j_m2");
  fit.gamma_max = json_number(quality_json, "gamma_max_j_m2");
  return fit;
}

CohesionModel read_cohesion_model(const ResultsStore& store, const std::string& density,
                                  const std::optional<std::string>& study) {
  const QueryResult found = store.query(fmt::format(
      "SELECT study, form, coefficients_json, quality_json FROM correlations WHERE kind = '{}' AND density = {} "
      "AND chosen = 1{} ORDER BY study",
      kCohesionOfGamma, quoted_sql(density), study ? " AND study = " + quoted_sql(*study) : std::string()));
  if (found.rows.empty())
    throw FitError(
        fmt::format("{} holds no c'(Γ) correlation for density '{}'{} (run `triax fit` first; "
                    "densities are loose, medium_dense)",
                    store.path().string(), density, study ? " in study " + *study : std::string()));
  if (found.rows.size() > 1) {
    std::string names;
    for (const auto& row : found.rows) names += (names.empty() ? "" : ", ") + row[0];
    throw FitError(fmt::format("several studies have a c'(Γ) for {}: {}; choose one with --study", density, names));
  }
  CohesionModel model;
  model.study = found.rows[0][0];
  model.density = density;
  model.cohesion = correlation_from_record(found.rows[0][1], found.rows[0][2], found.rows[0][3]);
  const QueryResult phi = store.query(fmt::format(
      "SELECT value FROM fits WHERE study = {} AND fit_kind = '{}' AND density = {} AND parameter = 'phi_deg' "
      "AND bond_strength IS NULL",
      quoted_sql(model.study), kMohrCoulombFixedPhi, quoted_sql(density)));
  if (phi.rows.empty() || phi.rows[0][0].empty())
    throw FitError(fmt::format("study {} has no friction angle for {} (run `triax fit` again)", model.study, density));
  model.phi_deg = number_or_nan(phi.rows[0][0]);
  return model;
}

}  // namespace triax::fitting
