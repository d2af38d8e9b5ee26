#!/usr/bin/python3
"""The figures of a finished study, from its results database (docs/database.md), as PNG and SVG.

usage: study_figures.py DB --out DIR [--study NAME] [--sigma-c PA] [--gamma J_M2]
                        [--lab-calibration CSV] [--triax EXECUTABLE]

Figures (docs/analysis.md, "Figures"): per density the shear curves (q, εv, bonds, contacts
against εa) by Γ at one σc and by σc at one Γ; the Mohr–Coulomb envelopes with the peak points;
c'(Γ) with its candidate correlations and the calibrated laboratory points; the critical state
lines in the e–ln p' plane; λ(Γ) and e1(Γ); the JKR contact law of the study's material (drawn
from `triax contact-curve`, the engine's own law). Writes DIR/figures.json, the list of figures
with their captions (and the figures that could not be drawn, with the reason).
"""
import argparse
import csv
import json
import math
import os
import sqlite3
import subprocess
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

DENSITY_NAMES = {"loose": "loose", "medium_dense": "medium dense", "pooled": "both densities"}
DENSITY_MARKERS = {"loose": "o", "medium_dense": "s", "pooled": "D"}
DENSITY_COLOURS = {"loose": "#1f5fa8", "medium_dense": "#c0392b", "pooled": "#2d7d46"}

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 150,
                     "svg.fonttype": "none"})


class NotDrawable(Exception):
    """A figure the data cannot support; its message says why."""


def connect_read_only(path):
    if not os.path.exists(path):
        raise SystemExit(f"no database {path}")
    return sqlite3.connect(f"file:{os.path.abspath(path)}?mode=ro", uri=True)


def resolve_study(db, requested):
    names = [row[0] for row in db.execute("SELECT name FROM studies ORDER BY name")]
    if requested:
        if requested not in names:
            raise SystemExit(f"no study '{requested}' in the database (it has: {', '.join(names) or 'none'})")
        return requested
    if len(names) != 1:
        raise SystemExit(f"the database holds {len(names)} studies ({', '.join(names)}): choose one with --study")
    return names[0]


def finished_cases(db, study):
    """The study's done cases with their summaries, one dict each."""
    db.row_factory = sqlite3.Row
    rows = db.execute(
        """SELECT n.key, n.label, c.density, c.confining_pressure_pa, c.bond_strength_j_m2, c.seed,
                  s.peak_q_pa, s.peak_sigma1_pa, s.peak_sigma3_pa, s.peak_axial_strain,
                  s.critical_p_pa, s.critical_q_pa, s.critical_void_ratio
           FROM study_nodes m JOIN nodes n USING (key) JOIN cases c USING (key)
           LEFT JOIN case_summaries s USING (key)
           WHERE m.study = ? AND n.kind = 'case' AND n.status = 'done' ORDER BY m.position""",
        (study,)).fetchall()
    db.row_factory = None
    cases = [dict(r) for r in rows]
    groups = case_groups(db, study, cases)
    refused = refused_quantities(db, study)
    for c in cases:
        c["group"] = groups.get(c["key"], "")
        c["peak_refused"] = refused.get((c["key"], "peak"))
        c["critical_refused"] = refused.get((c["key"], "critical_state"))
    return cases


def canonical_parameters(parameters_json):
    """The key=value lines of a node's canonical text (psd lines joined), as the analysis reads them."""
    text = json.loads(parameters_json or "{}").get("canonical", "")
    values = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep:
            values[key] = values[key] + "," + value if key in values else value
    return values


def case_groups(db, study, cases):
    """key → the values of the parameters that vary within a density besides Γ and σc ("" when none):
    the groups the analysis fits separately (docs/analysis.md, Groups)."""
    parameters = {}
    for key, text in db.execute("""SELECT n.key, n.parameters_json FROM study_nodes m JOIN nodes n USING (key)
                                   WHERE m.study = ? AND n.kind = 'case'""", (study,)):
        parameters[key] = canonical_parameters(text)
    seen = {}
    for c in cases:
        for name, value in parameters.get(c["key"], {}).items():
            seen.setdefault(name, {}).setdefault(c["density"], set()).add(value)
    axes = sorted(name for name, by_density in seen.items()
                  if name not in ("bond_strength", "confining_pressure", "density")
                  and any(len(values) > 1 for values in by_density.values()))
    return {key: ", ".join(f"{a}={values.get(a, '?')}" for a in axes) for key, values in parameters.items()}


def refused_quantities(db, study):
    """(key, affects) → the rules of docs/analysis.md (Validity) that refused it."""
    if not db.execute("SELECT 1 FROM sqlite_schema WHERE type = 'table' AND name = 'case_warnings'").fetchone():
        return {}
    out = {}
    for key, affects, rule in db.execute("""SELECT key, affects, rule FROM case_warnings
                                            WHERE study = ? AND invalidates = 1""", (study,)):
        out[(key, affects)] = (out[(key, affects)] + ", " if (key, affects) in out else "") + rule
    return out


def curve(db, key):
    rows = db.execute("""SELECT axial_strain, volumetric_strain, q_pa, bonds_intact, contacts, p_pa, void_ratio
                         FROM case_curves WHERE key = ? ORDER BY row""", (key,)).fetchall()
    if not rows:
        return None
    a = np.array(rows, dtype=float)
    return {"axial_strain": a[:, 0], "volumetric_strain": a[:, 1], "q": a[:, 2], "bonds": a[:, 3],
            "contacts": a[:, 4], "p": a[:, 5], "void_ratio": a[:, 6]}


def fit_value(db, study, kind, density, gamma, parameter, group=""):
    """(value, standard_error, exact) of one stored fit of the group, or None."""
    where = "bond_strength IS NULL" if gamma is None else "abs(bond_strength - ?) < 1e-9"
    arguments = (study, kind, density) + (() if gamma is None else (gamma,)) + (parameter, group)
    row = db.execute(f"""SELECT value, standard_error, coalesce(json_extract(details_json, '$.exact'), 0) FROM fits
                         WHERE study = ? AND fit_kind = ? AND density = ? AND {where} AND parameter = ?
                         AND coalesce(json_extract(details_json, '$.group'), '') = ?""", arguments).fetchone()
    return None if row is None or row[0] is None else (row[0], row[1], bool(row[2]))


def correlations(db, study, kind, density):
    rows = db.execute("""SELECT form, chosen, coefficients_json, quality_json FROM correlations
                         WHERE study = ? AND kind = ? AND density = ? ORDER BY chosen DESC, id""",
                      (study, kind, density)).fetchall()
    return [{"form": r[0], "chosen": bool(r[1]), "coefficients": json.loads(r[2]), "quality": json.loads(r[3])}
            for r in rows]


def evaluate_correlation(form, k, gamma):
    """The correlation forms of docs/analysis.md, at Γ (J/m², array)."""
    if form == "linear":
        return k["a"] + k["b"] * gamma
    if form == "quadratic":
        return k["a"] + k["b"] * gamma + k["c"] * gamma**2
    if form == "power":
        return k["a"] + k["b"] * np.power(gamma, k["k"])
    if form == "exponential_saturation":
        return k["a"] + k["b"] * (1.0 - np.exp(-gamma / k["gamma0_j_m2"]))
    raise ValueError(f"unknown correlation form {form}")


def correlation_label(c):
    aicc = c["quality"].get("aicc")
    r2 = c["quality"].get("r_squared")
    n = c["quality"].get("n")
    coefficients = [k for k in c["coefficients"] if k != "value_unit" and not k.endswith("_standard_error")]
    text = c["form"].replace("_", " ")
    details = []
    if aicc is not None:
        details.append(f"AICc {aicc:.1f}")
    if n is not None and n <= len(coefficients):
        details.append(f"exact through {n} points")  # R² = 1 by construction, not a measure of fit
    elif r2 is not None:
        details.append(f"R² {r2:.3f}")
    return text + (f" ({', '.join(details)})" if details else "") + (" — chosen" if c["chosen"] else "")


def log_axis_with_ticks(axis):
    """A log axis labelled with plain numbers at 1, 2, 5 × 10ⁿ (a short range has no decade inside)."""
    axis.axes.set_xscale("log") if axis is axis.axes.xaxis else axis.axes.set_yscale("log")
    axis.set_major_locator(matplotlib.ticker.LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_locator(matplotlib.ticker.LogLocator(base=10.0, subs=np.arange(1.0, 10.0)))
    axis.set_minor_formatter(matplotlib.ticker.NullFormatter())


def nearest(values, target):
    values = sorted(set(values))
    return min(values, key=lambda v: (abs(v - target), v)) if values else None


def save(fig, out_dir, name):
    png = os.path.join(out_dir, name + ".png")
    svg = os.path.join(out_dir, name + ".svg")
    for path, fmt in ((png, "png"), (svg, "svg")):
        partial = path + ".partial"
        fig.savefig(partial, format=fmt)
        os.replace(partial, path)
    plt.close(fig)
    return name + ".png", name + ".svg"


def ordered_colours(values, cmap_name, top):
    """One colour per distinct value, in order, from the colour map's start up to `top` of it."""
    cmap = plt.get_cmap(cmap_name)
    ordered = sorted(set(values))
    span = max(len(ordered) - 1, 1)
    return {v: cmap(top * i / span) for i, v in enumerate(ordered)}


def gamma_colours(gammas):
    # viridis up to its green: the yellow end is unreadable on white
    return ordered_colours(gammas, "viridis", 0.72)


def pressure_colours(pressures):
    # plasma up to its orange, for the same reason
    return ordered_colours(pressures, "plasma", 0.72)


# ---- figures --------------------------------------------------------------------------------------


def shear_panels(drawn, label_of, colour_of, title):
    """The shear-curve figure: q, q/p′, εv, e, intact bonds (only when some case has bonds) and
    contacts against εa in %, one line per (case, curve) of `drawn`; a curve is a dict of arrays
    axial_strain, q, p (Pa), volumetric_strain, void_ratio, bonds, contacts. Returns the figure and
    whether it has the bonds panel."""
    bonded = any(np.nanmax(k["bonds"]) > 0 for _, k in drawn)
    panels = [("q", "deviator stress q (kPa)", lambda k: k["q"] / 1e3),
              ("ratio", "stress ratio q/p′", lambda k: k["q"] / k["p"]),
              ("ev", "volumetric strain εv (%, contraction +)", lambda k: 100.0 * k["volumetric_strain"]),
              ("e", "void ratio e", lambda k: k["void_ratio"]),
              ("contacts", "contacts", lambda k: k["contacts"])]
    if bonded:  # an uncemented sample has no bonds: no empty panel for them
        panels.insert(4, ("bonds", "intact bonds", lambda k: k["bonds"]))
    fig, axes = plt.subplots(2, 3, figsize=(10.0, 5.8), sharex=True, constrained_layout=True)
    flat = axes.flatten()
    for ax, (panel, ylabel, value) in zip(flat, panels):
        for c, k in drawn:
            if panel == "bonds" and not np.nanmax(k["bonds"]) > 0:
                continue  # an uncemented case has no bonds to draw
            ax.plot(100.0 * k["axial_strain"], value(k), color=colour_of(c), label=label_of(c), lw=1.2)
        ax.set_ylabel(ylabel)
        ax.set_gid(f"panel-{panel}")  # the panel's name in the SVG, for tests and styling
    for ax in flat[len(panels):]:
        ax.remove()
    for index, ax in enumerate(flat[:len(panels)]):
        if index + 3 >= len(panels):  # no panel below it
            ax.set_xlabel("axial strain εa (%)")
            ax.tick_params(labelbottom=True)
    flat[0].legend(fontsize=7)
    fig.suptitle(title)
    return fig, bonded


def shear_curves(db, cases, density, vary, fixed_value, out_dir):
    """q, εv, bonds and contacts against εa for one density, one line per Γ (vary='gamma', σc fixed)
    or per σc (vary='pressure', Γ fixed)."""
    if vary == "gamma":
        fixed_key, varied_key, tolerance, palette = "confining_pressure_pa", "bond_strength_j_m2", 1e-6, gamma_colours
        label_of = lambda c: f"Γ = {c['bond_strength_j_m2']:g} J/m²"  # noqa: E731
        title = f"{DENSITY_NAMES[density]}, σc = {fixed_value / 1e3:g} kPa, by bond strength"
    else:
        fixed_key, varied_key, tolerance, palette = "bond_strength_j_m2", "confining_pressure_pa", 1e-9, pressure_colours
        label_of = lambda c: f"σc = {c['confining_pressure_pa'] / 1e3:g} kPa"  # noqa: E731
        title = f"{DENSITY_NAMES[density]}, Γ = {fixed_value:g} J/m², by confining pressure"
    chosen = [c for c in cases if c["density"] == density and abs(c[fixed_key] - fixed_value) < tolerance]
    chosen.sort(key=lambda c: c[varied_key])
    colours = palette([c[varied_key] for c in chosen])
    colour_of = lambda c: colours[c[varied_key]]  # noqa: E731
    drawn = [(c, curve(db, c["key"])) for c in chosen]
    drawn = [(c, k) for c, k in drawn if k is not None]
    if len(drawn) < 2:
        raise NotDrawable(f"fewer than 2 finished cases with curves for {title}")
    fig, bonded = shear_panels(drawn, label_of, colour_of, title)
    name = f"shear-{density}-" + (f"p{fixed_value / 1e3:g}-by-gamma" if vary == "gamma" else f"G{fixed_value:g}-by-pressure")
    return save(fig, out_dir, name), title + (": q, q/p′, εv, e, " + ("intact bonds, " if bonded else "") +
                                              "contacts against εa (uncemented samples have no bonds panel).")


def mohr_coulomb(db, study, cases, density, out_dir):
    """Peak states in the s–t plane with the fitted envelope t = c cos φ + s sin φ per Γ (and group);
    refused peaks (docs/analysis.md, Validity) drawn as crosses, in no envelope."""
    mine = [c for c in cases if c["density"] == density and c["peak_sigma1_pa"] is not None]
    if not mine:
        raise NotDrawable(f"no peak states for the {DENSITY_NAMES[density]} samples")
    series = sorted({(c["group"], c["bond_strength_j_m2"]) for c in mine})
    colours = dict(zip(series, ordered_colours(range(len(series)), "viridis", 0.72).values()))
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    s_max = 0.0
    any_refused = False
    for group, gamma in series:
        points = [c for c in mine if c["bond_strength_j_m2"] == gamma and c["group"] == group]
        colour = colours[(group, gamma)]
        used = [c for c in points if not c["peak_refused"]]
        refused = [c for c in points if c["peak_refused"]]
        s_of = lambda sel: np.array([(c["peak_sigma1_pa"] + c["peak_sigma3_pa"]) / 2e3 for c in sel])  # noqa: E731
        t_of = lambda sel: np.array([(c["peak_sigma1_pa"] - c["peak_sigma3_pa"]) / 2e3 for c in sel])  # noqa: E731
        s_max = max(s_max, s_of(points).max())
        phi = fit_value(db, study, "mohr_coulomb", density, gamma, "phi_deg", group)
        cohesion = fit_value(db, study, "mohr_coulomb", density, gamma, "c_pa", group)
        label = f"Γ = {gamma:g} J/m²" + (f" [{group}]" if group else "")
        if phi and cohesion:
            # c as in the table's Mohr–Coulomb row: this envelope's own intercept (not c′ at the density's φ)
            label += f": φ = {phi[0]:.1f}°, c = {cohesion[0] / 1e3:.1f} kPa" + (" (exact, 2 points)" if phi[2] else "")
            line_s = np.linspace(0.0, 1.1 * s_of(points).max(), 50)
            rad = math.radians(phi[0])
            ax.plot(line_s, cohesion[0] / 1e3 * math.cos(rad) + line_s * math.sin(rad), color=colour, lw=1)
        elif used:
            label += ": no envelope (fewer than 2 valid peaks)"
        if used:
            ax.plot(s_of(used), t_of(used), DENSITY_MARKERS[density], color=colour, label=label, ms=5)
        else:
            ax.plot([], [], DENSITY_MARKERS[density], color=colour, label=label + ": every peak refused")
        if refused:
            any_refused = True
            ax.plot(s_of(refused), t_of(refused), "x", color=colour, ms=7)
    if any_refused:
        ax.plot([], [], "x", color="0.3", label="peak refused by the validity rules (not fitted)")
    ax.set_xlim(0.0, 1.1 * s_max)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("s = (σ1 + σ3)/2 at the peak (kPa)")
    ax.set_ylabel("t = (σ1 − σ3)/2 at the peak (kPa)")
    ax.legend(fontsize=7)
    title = f"Mohr–Coulomb envelopes, {DENSITY_NAMES[density]} samples"
    ax.set_title(title)
    return save(fig, out_dir, f"mohr-coulomb-{density}"), (
        title + ": peak states (points; crosses: refused, docs/analysis.md) and the least-squares envelope per Γ "
        "(lines); c is each envelope's own intercept, as in the report's Mohr–Coulomb table.")


def cohesion_vs_gamma(db, study, densities, lab_rows, out_dir):
    fig, ax = plt.subplots(figsize=(5.6, 4.4), constrained_layout=True)
    drawn = False
    gamma_max = 0.0
    for density in densities:
        rows = db.execute("""SELECT bond_strength, value, standard_error FROM fits WHERE study = ?
                             AND fit_kind = 'mohr_coulomb_fixed_phi' AND density = ? AND parameter = 'c_prime_pa'
                             AND bond_strength IS NOT NULL ORDER BY bond_strength""", (study, density)).fetchall()
        if not rows:
            continue
        drawn = True
        phi = fit_value(db, study, "mohr_coulomb_fixed_phi", density, None, "phi_deg")
        g = np.array([r[0] for r in rows])
        gamma_max = max(gamma_max, g.max())
        cp = np.array([r[1] for r in rows]) / 1e3
        se = np.array([r[2] if r[2] is not None else 0.0 for r in rows]) / 1e3
        label = DENSITY_NAMES[density] + (f" (φ = {phi[0]:.1f}°)" if phi else "")
        colour = DENSITY_COLOURS[density]
        ax.errorbar(g, cp, yerr=se, fmt=DENSITY_MARKERS[density], color=colour, capsize=3, label=label)
        grid = np.linspace(0.0, 1.15 * g.max() if g.max() > 0 else 1.0, 200)
        for c in correlations(db, study, "c_prime_vs_gamma", density):
            ax.plot(grid, evaluate_correlation(c["form"], c["coefficients"], grid) / 1e3,
                    color=colour, lw=1.4 if c["chosen"] else 0.7, ls="-" if c["chosen"] else ":",
                    label=f"{DENSITY_NAMES[density]}: {correlation_label(c)}" if c["chosen"] else None)
    if not drawn:
        raise NotDrawable("no c' fits stored: run `triax fit` on a study with several pressures")
    if lab_rows:
        for density in densities:
            mine = [r for r in lab_rows if r["density"] == density and r["gamma_j_m2"] not in ("", "nan")]
            if not mine:
                continue
            g = np.array([float(r["gamma_j_m2"]) for r in mine])
            cp = np.array([float(r["c_prime_pa"]) for r in mine]) / 1e3
            xerr = np.array([float(r["gamma_standard_error_j_m2"]) if r["gamma_standard_error_j_m2"] not in ("", "nan")
                             else 0.0 for r in mine])
            ax.errorbar(g, cp, xerr=xerr, fmt="*", ms=10, capsize=3, mfc="none", color=DENSITY_COLOURS[density],
                        label=f"laboratory samples, {DENSITY_NAMES[density]} (calibrated Γ)")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("bond strength Γ (J/m²)")
    ax.set_ylabel("cohesion c′ at the density's φ (kPa)")
    ax.legend(fontsize=7)
    title = "Cohesion against bond strength"
    ax.set_title(title)
    return save(fig, out_dir, "cohesion-vs-gamma"), (
        title + ": c′ per Γ (points, ± standard error), the chosen correlation (solid) and the other candidates "
        "(dotted), and the laboratory samples placed at their calibrated Γ (stars).")


def critical_state_lines(db, study, cases, out_dir):
    mine = [c for c in cases if c["critical_p_pa"] is not None and c["critical_void_ratio"] is not None
            and not c["critical_refused"]]
    if len(mine) < 2:
        raise NotDrawable("fewer than 2 valid critical states (docs/analysis.md, Validity): the study must ask for "
                          "them, shear to its final strain, and end stationary without a spike")
    colours = gamma_colours([c["bond_strength_j_m2"] for c in mine])
    fig, ax = plt.subplots(figsize=(5.6, 4.4), constrained_layout=True)
    for gamma in sorted(colours):
        points = [c for c in mine if c["bond_strength_j_m2"] == gamma]
        for density in ("loose", "medium_dense"):
            sel = [c for c in points if c["density"] == density]
            if sel:
                ax.plot([c["critical_p_pa"] / 1e3 for c in sel], [c["critical_void_ratio"] for c in sel],
                        DENSITY_MARKERS[density], color=colours[gamma], ms=5, mfc="none" if density == "loose" else None)
        e1 = fit_value(db, study, "critical_state_line", "pooled", gamma, "e1")
        lam = fit_value(db, study, "critical_state_line", "pooled", gamma, "lambda")
        if e1 and lam:
            p = np.geomspace(min(c["critical_p_pa"] for c in points) / 1.3e3, max(c["critical_p_pa"] for c in points) * 1.3 / 1e3, 50)
            ax.plot(p, e1[0] - lam[0] * np.log(p), color=colours[gamma], lw=1,
                    label=f"Γ = {gamma:g} J/m²: e1 = {e1[0]:.3f}, λ = {lam[0]:.4f}" + (" (exact, 2 points)" if e1[2] else ""))
        else:
            ax.plot([], [], "-", color=colours[gamma], label=f"Γ = {gamma:g} J/m²: no line fitted to both densities")
    log_axis_with_ticks(ax.xaxis)
    ax.set_xlabel("mean effective stress p′ at the critical state (kPa, log scale)")
    ax.set_ylabel("void ratio e")
    ax.plot([], [], "o", color="0.3", mfc="none", label="loose")
    ax.plot([], [], "s", color="0.3", label="medium dense")
    ax.legend(fontsize=7)
    title = "Critical state lines e = e1 − λ ln(p′/1 kPa)"
    ax.set_title(title)
    return save(fig, out_dir, "critical-state-lines"), (
        title + ": critical states (open: loose, filled: medium dense) and the line fitted to both densities per Γ.")


def csl_parameters(db, study, out_dir):
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 3.6), constrained_layout=True)
    drawn = False
    for ax, parameter, kind, label in ((axes[0], "lambda", "lambda_vs_gamma", "slope λ"),
                                       (axes[1], "e1", "e1_vs_gamma", "e1 (e at p′ = 1 kPa)")):
        for density in ("pooled", "loose", "medium_dense"):
            rows = db.execute("""SELECT bond_strength, value, standard_error FROM fits WHERE study = ?
                                 AND fit_kind = 'critical_state_line' AND density = ? AND parameter = ?
                                 ORDER BY bond_strength""", (study, density, parameter)).fetchall()
            rows = [r for r in rows if r[1] is not None]
            if not rows:
                continue
            drawn = True
            g = np.array([r[0] for r in rows])
            v = np.array([r[1] for r in rows])
            se = np.array([r[2] if r[2] is not None else 0.0 for r in rows])
            colour = DENSITY_COLOURS[density]
            ax.errorbar(g, v, yerr=se, fmt=DENSITY_MARKERS[density], color=colour, capsize=3,
                        label=DENSITY_NAMES[density], mfc="none" if density == "loose" else None)
            grid = np.linspace(0.0, 1.1 * g.max() if g.max() > 0 else 1.0, 100)
            for c in correlations(db, study, kind, density):
                if c["chosen"]:
                    ax.plot(grid, evaluate_correlation(c["form"], c["coefficients"], grid), color=colour, lw=1)
        ax.set_xlabel("bond strength Γ (J/m²)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    if not drawn:
        raise NotDrawable("no critical state lines stored")
    fig.suptitle("Critical state parameters against bond strength (lines: chosen correlations)")
    return save(fig, out_dir, "csl-parameters-vs-gamma"), (
        "λ(Γ) and e1(Γ): critical-state-line parameters per Γ (± standard error) for both densities together and each "
        "density, with the chosen correlation of each.")


TRADE_QUANTITIES = [("peak_q_relative", "peak q (relative)"), ("peak_axial_strain", "εa at peak"),
                    ("critical_void_ratio", "critical e"), ("phi_deg", "φ′ (°)"), ("c_prime_pa", "c′ (Pa)"),
                    ("lambda", "λ"), ("intact_bonds_fraction", "bond curve")]


def trade_rows(db, study):
    """The stored fidelity trade (docs/fidelity.md): {preset: {quantity: (error, scatter, cost, particles, n)}}."""
    rows = db.execute("""SELECT json_extract(details_json, '$.preset'), parameter, value,
                                json_extract(details_json, '$.seed_scatter_at_paper'),
                                json_extract(details_json, '$.core_seconds_per_case'),
                                json_extract(details_json, '$.particles'), n
                         FROM fits WHERE study = ? AND fit_kind = 'fidelity_trade' ORDER BY id""", (study,)).fetchall()
    table = {}
    for preset, quantity, error, scatter, cost, particles, n in rows:
        table.setdefault(preset, {})[quantity] = (error, scatter, cost, particles, n)
    return table


def fidelity_trade(db, study, out_dir):
    """Per preset: cost of a test against the error of each quantity in units of the paper seed scatter."""
    table = trade_rows(db, study)
    if len(table) < 2:
        raise NotDrawable("no fidelity trade stored (a study with paper and other presets, then `triax fit`)")
    presets = list(table)
    fig, axes = plt.subplots(1, 2, figsize=(8.6, 3.8), constrained_layout=True, gridspec_kw={"width_ratios": [1, 1.6]})
    cost = [next(iter(table[p].values()))[2] for p in presets]
    bars = axes[0].bar(presets, cost, color="0.5")
    axes[0].bar_label(bars, labels=[f"{c:.3g} s" for c in cost], fontsize=7)
    axes[0].set_yscale("log")
    axes[0].yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    axes[0].yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[0].set_ylabel("core time per test (s, log scale)")
    axes[0].set_title("cost")
    drawn = False
    width = 0.8 / max(1, len(presets) - 1)
    for i, preset in enumerate([p for p in presets if p != "paper"]):
        ratios = []
        for quantity, _ in TRADE_QUANTITIES:
            error, scatter = table[preset].get(quantity, (None, None))[:2]
            ratios.append(error / scatter if error is not None and scatter not in (None, 0) else np.nan)
        x = np.arange(len(TRADE_QUANTITIES)) + (i - (len(presets) - 2) / 2) * width
        axes[1].bar(x, ratios, width=width, label=preset)
        drawn = drawn or bool(np.isfinite(ratios).any())
    if not drawn:
        axes[1].text(0.5, 0.5, "one seed at paper fidelity: no seed scatter to compare with\n(the errors are in the table)",
                     ha="center", va="center", transform=axes[1].transAxes, fontsize=8)
    axes[1].axhline(1.0, color="k", lw=0.8, ls="--")
    axes[1].set_yscale("log")
    axes[1].yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    axes[1].set_xticks(np.arange(len(TRADE_QUANTITIES)), [label for _, label in TRADE_QUANTITIES], rotation=20)
    axes[1].set_ylabel("RMS error ÷ paper seed scatter (log scale)")
    axes[1].set_title("error against paper fidelity (dashed: the seed scatter)")
    axes[1].legend(fontsize=7)
    return save(fig, out_dir, "fidelity-trade"), (
        "Speed against accuracy: the core time of a test per fidelity preset, and the RMS difference of each result "
        "from paper fidelity on the same seed, in units of the seed-to-seed scatter at paper fidelity (below 1: "
        "within the scatter).")


def case_material(db, study):
    """Young's modulus (Pa), Poisson's ratio and the mean diameter by count (m) of the study's cases."""
    row = db.execute("""SELECT n.parameters_json FROM study_nodes m JOIN nodes n USING (key)
                        WHERE m.study = ? AND n.kind = 'case' LIMIT 1""", (study,)).fetchone()
    if row is None:
        raise NotDrawable("the study has no cases")
    text = json.loads(row[0]).get("canonical", "")
    values, classes = {}, []
    for line in text.splitlines():
        key, _, value = line.partition("=")
        if key == "psd":
            diameter, _, count = value.partition(":")
            classes.append((float(diameter), float(count)))
        else:
            values[key] = value
    total = sum(n for _, n in classes)
    mean_diameter = sum(d * n for d, n in classes) / total if total > 0 else 2.2e-4
    return float(values.get("material.young_modulus", 70e9)), float(values.get("material.poisson_ratio", 0.3)), mean_diameter


def jkr_contact_law(db, study, cases, triax, out_dir):
    """The normal force against overlap of the engine's law for the study's Γ values, for a pair of
    spheres of the mean diameter: loaded, unloaded into tension, pulled apart until the bond breaks."""
    if not triax:
        raise NotDrawable("no triax executable given (--triax) to evaluate the contact law")
    young, poisson, diameter = case_material(db, study)
    radius = diameter / 2.0
    gammas = sorted({c["bond_strength_j_m2"] for c in cases} | {0.0})
    if len(gammas) < 2:
        gammas = [0.0, 20.0]
    # Overlap range for the plot only: a few times the largest bond's break overlap (docs/model.md eq. jkr-failure-overlap).
    e_star = young / (2.0 * (1.0 - poisson**2))
    r_star = radius / 2.0
    fnc = 1.5 * math.pi * max(gammas) * r_star
    break_overlap = (3.0 * fnc**2 / (16.0 * r_star * e_star**2)) ** (1.0 / 3.0) / 3.0 ** (2.0 / 3.0)
    high, low = 3.0 * break_overlap, -1.6 * break_overlap
    colours = gamma_colours(gammas)
    fig, ax = plt.subplots(figsize=(5.6, 4.2), constrained_layout=True)
    with tempfile.TemporaryDirectory() as scratch:
        for gamma in gammas:
            out = os.path.join(scratch, f"g{gamma:g}.csv")
            command = [triax, "contact-curve", "--radius1", repr(radius), "--radius2", repr(radius),
                       "--young-modulus", repr(young), "--poisson-ratio", repr(poisson), "--gamma", repr(gamma),
                       "--from", repr(high), "--to", repr(low), "--points", "801", "--out", out]
            if gamma > 0:
                command.append("--bonded")
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
            with open(out, newline="") as f:
                rows = list(csv.DictReader(f))
            alpha = np.array([float(r["overlap_m"]) for r in rows])
            force = np.array([float(r["normal_force_N"]) for r in rows])
            label = "Hertz (Γ = 0)" if gamma == 0 else f"bonded, Γ = {gamma:g} J/m²"
            ax.plot(alpha * 1e9, force * 1e3, color=colours[gamma] if gamma > 0 else "k",
                    ls="--" if gamma == 0 else "-", lw=1.2, label=label)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.axvline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("overlap α (nm; negative: apart)")
    ax.set_ylabel("normal force Fn (mN; negative: tension)")
    ax.legend(fontsize=7)
    title = f"Contact law for two spheres of d = {diameter * 1e3:.3f} mm"
    ax.set_title(title)
    return save(fig, out_dir, "jkr-contact-law"), (
        title + ": Hertz, and the modified JKR bond unloaded from compression into tension until it breaks at the "
        "maximum tension −Fnc (then no force while apart).")


def make_figures(db_path, out_dir, study=None, sigma_c=None, gamma=None, lab_csv=None, triax=None):
    """Draws every figure it can; returns the study name and the manifest (list of dicts)."""
    os.makedirs(out_dir, exist_ok=True)
    db = connect_read_only(db_path)
    study = resolve_study(db, study)
    cases = finished_cases(db, study)
    if not cases:
        raise SystemExit(f"study '{study}' has no finished case yet")
    densities = [d for d in ("loose", "medium_dense") if any(c["density"] == d for c in cases)]
    pressures = [c["confining_pressure_pa"] for c in cases]
    gammas = [c["bond_strength_j_m2"] for c in cases]
    if sigma_c is not None and not any(abs(p - sigma_c) <= 1e-9 * sigma_c for p in pressures):
        raise SystemExit(f"--sigma-c {sigma_c / 1e3:g} kPa: the study has no finished case at that confining pressure "
                         f"(it has {', '.join(f'{p / 1e3:g}' for p in sorted(set(pressures)))} kPa)")
    if gamma is not None and not any(abs(g - gamma) <= 1e-9 * max(gamma, 1.0) for g in gammas):
        raise SystemExit(f"--gamma {gamma:g} J/m²: the study has no finished case at that bond strength "
                         f"(it has {', '.join(f'{g:g}' for g in sorted(set(gammas)))} J/m²)")
    sigma_c = nearest(pressures, sigma_c if sigma_c is not None else 300e3)
    bonded = [g for g in gammas if g > 0] or gammas
    gamma = nearest(bonded, gamma if gamma is not None else 20.0)
    lab_rows = []
    if lab_csv:
        with open(lab_csv, newline="") as f:
            lab_rows = list(csv.DictReader(f))
    jobs = []
    for density in densities:
        jobs.append((f"shear curves by Γ, {density}", lambda d=density: shear_curves(db, cases, d, "gamma", sigma_c, out_dir)))
        jobs.append((f"shear curves by σc, {density}", lambda d=density: shear_curves(db, cases, d, "pressure", gamma, out_dir)))
    for density in densities:
        jobs.append((f"Mohr–Coulomb, {density}", lambda d=density: mohr_coulomb(db, study, cases, d, out_dir)))
    jobs.append(("c'(Γ)", lambda: cohesion_vs_gamma(db, study, densities, lab_rows, out_dir)))
    jobs.append(("critical state lines", lambda: critical_state_lines(db, study, cases, out_dir)))
    jobs.append(("λ(Γ), e1(Γ)", lambda: csl_parameters(db, study, out_dir)))
    jobs.append(("JKR contact law", lambda: jkr_contact_law(db, study, cases, triax, out_dir)))
    if len(trade_rows(db, study)) >= 2:
        jobs.append(("fidelity trade", lambda: fidelity_trade(db, study, out_dir)))
    manifest = []
    for what, draw in jobs:
        try:
            (png, svg), caption = draw()
            manifest.append({"figure": what, "png": png, "svg": svg, "caption": caption})
        except NotDrawable as reason:
            plt.close("all")
            manifest.append({"figure": what, "skipped": str(reason)})
    partial = os.path.join(out_dir, "figures.json.partial")
    with open(partial, "w") as f:
        json.dump({"study": study, "sigma_c_pa": sigma_c, "gamma_j_m2": gamma, "figures": manifest}, f, indent=1)
    os.replace(partial, os.path.join(out_dir, "figures.json"))
    return study, manifest


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("db")
    parser.add_argument("--out", required=True, help="folder for the figures")
    parser.add_argument("--study")
    parser.add_argument("--sigma-c", type=float, help="σc (Pa) of the curves by Γ (default: nearest to 300 kPa)")
    parser.add_argument("--gamma", type=float, help="Γ (J/m²) of the curves by σc (default: nearest to 20)")
    parser.add_argument("--lab-calibration", help="CSV written by `triax calibrate --out`")
    parser.add_argument("--triax", help="the triax executable (for the contact-law figure)")
    args = parser.parse_args()
    study, manifest = make_figures(args.db, args.out, args.study, args.sigma_c, args.gamma, args.lab_calibration,
                                   args.triax)
    for item in manifest:
        if "skipped" in item:
            print(f"  not drawn: {item['figure']}: {item['skipped']}")
        else:
            print(f"  {os.path.join(args.out, item['png'])} (+ .svg)")
    print(f"study {study}: {sum('png' in m for m in manifest)} figures in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
