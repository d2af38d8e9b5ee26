#!/usr/bin/python3
"""One self-contained HTML report of a study: its figures embedded (drawn by study_figures.py),
the tables of fits and correlations, the laboratory calibration, and every case's parameters,
results and provenance, read from the results database (docs/database.md).

usage: report.py DB --figures DIR --out REPORT.html [--study NAME] [--lab-calibration CSV]
"""
import argparse
import base64
import csv
import datetime
import html
import json
import os
import sqlite3
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from study_figures import DENSITY_NAMES, TRADE_QUANTITIES, connect_read_only, resolve_study, trade_rows  # noqa: E402

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 70em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.8em 0; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
th { background: #f2f2f2; } td.text { text-align: left; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; } pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; }
.note { color: #a40; }
"""


def cell(value, digits=4):
    if value is None:
        return '<td class="text">—</td>'
    if isinstance(value, float):
        return f"<td>{value:.{digits}g}</td>"
    if isinstance(value, int):
        return f"<td>{value}</td>"
    return f'<td class="text">{html.escape(str(value))}</td>'


def table(headers, rows, digits=4):
    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in headers) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(cell(v, digits) for v in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def figures_section(folder):
    manifest_path = os.path.join(folder, "figures.json")
    with open(manifest_path) as f:
        manifest = json.load(f)
    parts = []
    for number, item in enumerate([m for m in manifest["figures"] if "png" in m], start=1):
        with open(os.path.join(folder, item["png"]), "rb") as f:
            data = base64.b64encode(f.read()).decode("ascii")
        parts.append(f'<figure id="figure-{number}"><img src="data:image/png;base64,{data}" '
                     f'alt="{html.escape(item["figure"])}" data-file="{html.escape(item["png"])}">'
                     f"<figcaption>Figure {number}. {html.escape(item['caption'])} "
                     f"(<code>{html.escape(item['png'])}</code>, <code>{html.escape(item['svg'])}</code>)"
                     "</figcaption></figure>")
    skipped = [m for m in manifest["figures"] if "skipped" in m]
    if skipped:
        parts.append("<p>Not drawn:</p><ul>" + "".join(
            f"<li>{html.escape(m['figure'])}: {html.escape(m['skipped'])}</li>" for m in skipped) + "</ul>")
    return "\n".join(parts), manifest


def fits_section(db, study):
    parts = []
    rows = db.execute("""SELECT density, bond_strength,
                           max(CASE WHEN parameter = 'phi_deg' THEN value END),
                           max(CASE WHEN parameter = 'phi_deg' THEN standard_error END),
                           max(CASE WHEN parameter = 'c_pa' THEN value END) / 1e3,
                           max(CASE WHEN parameter = 'c_pa' THEN standard_error END) / 1e3,
                           max(r_squared), max(n), coalesce(json_extract(details_json, '$.group'), ''),
                           max(json_extract(details_json, '$.exact'))
                         FROM fits WHERE study = ? AND fit_kind = 'mohr_coulomb'
                         GROUP BY density, bond_strength, 9 ORDER BY 9, density, bond_strength""",
                      (study,)).fetchall()
    parts.append("<h3>Mohr–Coulomb envelopes per density and Γ (peak states)</h3>")
    parts.append("<p>c is the envelope's own intercept at this Γ (with its own φ); c′ below uses the density's "
                 "average φ. A line through 2 pressures is exact: no R², no standard errors.</p>")
    parts.append(table(["group", "density", "Γ (J/m²)", "φ (°)", "± (°)", "c (kPa)", "± (kPa)", "R²", "n"],
                       [(r[8] or "all", DENSITY_NAMES.get(r[0], r[0])) + tuple(r[1:6]) +
                        (r[6] if r[6] is not None else ("exact" if r[9] else None), r[7]) for r in rows]) if rows
                 else "<p>No Mohr–Coulomb fit stored (run <code>triax fit</code>).</p>")
    rows = db.execute("""SELECT f.density, p.value, p.standard_error, f.bond_strength, f.value / 1e3,
                                f.standard_error / 1e3, f.n
                         FROM fits f LEFT JOIN fits p ON p.study = f.study AND p.fit_kind = f.fit_kind
                              AND p.density = f.density AND p.parameter = 'phi_deg' AND p.bond_strength IS NULL
                         WHERE f.study = ? AND f.fit_kind = 'mohr_coulomb_fixed_phi' AND f.parameter = 'c_prime_pa'
                         ORDER BY f.density, f.bond_strength""", (study,)).fetchall()
    parts.append("<h3>Cohesion c′ with the density's average φ</h3>")
    parts.append(table(["density", "φ (°)", "± (°)", "Γ (J/m²)", "c′ (kPa)", "± (kPa)", "n"],
                       [(DENSITY_NAMES.get(r[0], r[0]),) + tuple(r[1:]) for r in rows]) if rows else "<p>None.</p>")
    rows = db.execute("""SELECT bond_strength, density,
                           max(CASE WHEN parameter = 'e1' THEN value END),
                           max(CASE WHEN parameter = 'e1' THEN standard_error END),
                           max(CASE WHEN parameter = 'lambda' THEN value END),
                           max(CASE WHEN parameter = 'lambda' THEN standard_error END),
                           max(r_squared), max(n),
                           max(json_extract(details_json, '$.one_line_test.p_value'))
                         FROM fits WHERE study = ? AND fit_kind = 'critical_state_line'
                         GROUP BY bond_strength, density ORDER BY bond_strength, density""", (study,)).fetchall()
    parts.append("<h3>Critical state lines e = e1 − λ ln(p′/1 kPa)</h3>")
    parts.append(table(["Γ (J/m²)", "density", "e1", "±", "λ", "±", "R²", "n", "one line for both: p-value"],
                       [(r[0], DENSITY_NAMES.get(r[1], r[1])) + tuple(r[2:]) for r in rows]) if rows
                 else "<p>No critical state line stored.</p>")
    rows = db.execute("""SELECT kind, density, form, chosen, coefficients_json, quality_json FROM correlations
                         WHERE study = ? ORDER BY kind, density, chosen DESC, id""", (study,)).fetchall()
    parts.append("<h3>Correlations with Γ (chosen: lowest AICc, docs/analysis.md)</h3>")
    body = []
    for kind, density, form, chosen, coefficients, quality in rows:
        k = json.loads(coefficients)
        q = json.loads(quality)
        terms = ", ".join(f"{name} = {value:.5g}" + (f" ± {k.get(name + '_standard_error'):.3g}"
                                                      if k.get(name + "_standard_error") is not None else "")
                          for name, value in k.items()
                          if not name.endswith("_standard_error") and name != "value_unit" and value is not None)
        body.append((kind, DENSITY_NAMES.get(density, density), form.replace("_", " "), "yes" if chosen else "",
                     terms, q.get("aicc"), q.get("r_squared"), q.get("n")))
    parts.append(table(["correlation", "density", "form", "chosen", "coefficients", "AICc", "R²", "n"], body) if body
                 else "<p>None.</p>")
    return "\n".join(parts)


def trade_section(db, study):
    table_rows = trade_rows(db, study)
    if len(table_rows) < 2:
        return ""
    labels = dict(TRADE_QUANTITIES)
    body = []
    for preset, quantities in table_rows.items():
        for quantity, (error, scatter, cost, particles, n) in quantities.items():
            body.append((preset, particles, cost, labels.get(quantity, quantity), error, scatter,
                         error / scatter if error is not None and scatter else None, n))
    return ("<h2>Speed against accuracy</h2><p>Per fidelity preset: spheres and core time per test (its own run plus "
            "its share of its prepared sample), the RMS difference of each result from paper fidelity on the same "
            "seed, and the seed-to-seed scatter at paper fidelity, the yardstick (docs/fidelity.md).</p>" +
            table(["preset", "spheres", "core s per test", "quantity", "RMS error", "paper seed scatter",
                   "error ÷ scatter", "matched"], body))


def lab_section(path):
    if not path or not os.path.exists(path):
        return ""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))

    def number(text, scale=1.0):
        return float(text) / scale if text not in ("", None) else None

    body = [(r["sample"], DENSITY_NAMES.get(r["density"], r["density"]), number(r["sigma3_pa"], 1e3),
             number(r["q_pa"], 1e3), number(r["phi_deg"]), number(r["c_prime_pa"], 1e3), number(r["gamma_j_m2"]),
             number(r["gamma_standard_error_j_m2"]),
             r["form"] + (", extrapolated" if r["extrapolated"] == "1" else "") + (r["remark"] or ""))
            for r in rows]
    return ("<h2>Laboratory calibration</h2><p>The bond strength that reproduces each laboratory peak, from the "
            "chosen c′(Γ) (docs/analysis.md, Calibration).</p>" +
            table(["sample", "density", "σ3 (kPa)", "q (kPa)", "φ (°)", "c′ (kPa)", "Γ (J/m²)", "± (J/m²)", "form"],
                  body))


def case_warnings(db, study):
    """key → [(source, affects, rule, invalidates, message)]: the run's warnings on the case or on the
    preparation it started from, and this study's analysis verdicts (docs/database.md, case_warnings)."""
    if not db.execute("SELECT 1 FROM sqlite_schema WHERE type = 'table' AND name = 'case_warnings'").fetchone():
        return {}
    found = {}
    rows = db.execute("""SELECT n.key, w.source, w.affects, w.rule, w.invalidates, w.message
                         FROM study_nodes m JOIN nodes n ON n.key = m.key
                         JOIN case_warnings w ON (w.key = n.key OR w.key = n.depends_on)
                              AND (w.study IS NULL OR w.study = m.study)
                         WHERE m.study = ? AND n.kind = 'case'
                         ORDER BY m.position, w.source DESC, w.affects""", (study,)).fetchall()
    for key, *warning in rows:
        found.setdefault(key, []).append(tuple(warning))
    return found


def refused(warnings, affects):
    """The rules that refuse `affects`, or None when it is usable."""
    rules = [w[2] for w in warnings if w[3] and w[1] == affects]
    return "refused: " + ", ".join(rules) if rules else None


def warnings_section(db, study, labels):
    found = case_warnings(db, study)
    if not found:
        return "<h2>Warnings</h2><p>No case raised a warning, and the analysis refused nothing.</p>"
    body = [(labels.get(key, key), source, affects, rule, "refused" if invalidates else "noted", message)
            for key, warnings in found.items() for source, affects, rule, invalidates, message in warnings]
    return ("<h2>Warnings</h2><p>What each case's run raised and what the analysis refused "
            "(docs/analysis.md, Validity). A refused quantity is in no fit and no figure's fitted line; "
            "the results table above marks it.</p>" +
            table(["case", "source", "affects", "rule", "verdict", "message"], body))


def cases_section(db, study):
    rows = db.execute("""SELECT n.label, n.status, c.density, c.confining_pressure_pa / 1e3, c.bond_strength_j_m2,
                                c.seed, c.particle_count, c.fidelity, c.shear_strain_rate,
                                s.void_ratio_start_of_shear, s.bonds_created, s.bonds_broken_before_peak,
                                s.bonds_broken_after_peak, s.peak_q_pa / 1e3, s.peak_axial_strain,
                                s.critical_p_pa / 1e3, s.critical_q_pa / 1e3, s.critical_void_ratio, n.wall_seconds,
                                c.code_version, c.build_type, c.host, c.started_at, c.finished_at, n.key, n.failure
                         FROM study_nodes m JOIN nodes n USING (key) LEFT JOIN cases c USING (key)
                         LEFT JOIN case_summaries s USING (key)
                         WHERE m.study = ? AND n.kind = 'case' ORDER BY m.position""", (study,)).fetchall()
    warnings = case_warnings(db, study)

    def judged(row):
        w = warnings.get(row[24], [])
        peak, critical = refused(w, "peak"), refused(w, "critical_state")
        noted = "; ".join(f"{rule} ({affects})" for source, affects, rule, invalidates, message in w
                          if not invalidates)
        return (row[0], row[1], DENSITY_NAMES.get(row[2], row[2]), row[3], row[4], row[9], row[10], row[11], row[12],
                row[13], row[14], peak or "yes", row[15], row[16], row[17], critical or "yes", noted or None)

    results = table(["case", "status", "density", "σc (kPa)", "Γ (J/m²)", "e start of shear", "bonds made",
                     "broken before peak", "after peak", "peak q (kPa)", "εa at peak", "peak used?",
                     "critical p′ (kPa)", "critical q (kPa)", "critical e", "critical state used?", "warnings"],
                    [judged(r) for r in rows])
    provenance = table(["case", "seed", "particles", "fidelity", "ε̇ (1/s)", "wall (s)", "code version", "build",
                        "host", "started (UTC)", "finished (UTC)", "cache key", "failure"],
                       [(r[0], r[5], r[6], r[7], r[8], r[18], r[19], r[20], r[21], r[22], r[23], r[24][:16] + "…",
                         r[25]) for r in rows])
    preparations = db.execute("""SELECT n.label, n.status, n.wall_seconds, n.finished_at FROM study_nodes m
                                 JOIN nodes n USING (key) WHERE m.study = ? AND n.kind = 'preparation'
                                 ORDER BY m.position""", (study,)).fetchall()
    labels = {r[24]: r[0] for r in rows}
    return ("<h2>Cases: results</h2><p>As measured; a peak or critical state the analysis refused is marked "
            "<em>refused</em> with its rule.</p>" + results + warnings_section(db, study, labels) +
            "<h2>Cases: provenance</h2>" + provenance +
            "<h3>Shared preparations</h3>" + table(["preparation", "status", "wall (s)", "finished (UTC)"], preparations))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("db")
    parser.add_argument("--figures", required=True, help="folder written by study_figures.py")
    parser.add_argument("--out", required=True)
    parser.add_argument("--study")
    parser.add_argument("--lab-calibration")
    args = parser.parse_args()
    db = connect_read_only(args.db)
    study = resolve_study(db, args.study)
    description, definition = db.execute("SELECT definition_path, definition_text FROM studies WHERE name = ?",
                                         (study,)).fetchone()
    counts = dict(db.execute("""SELECT n.status, count(*) FROM study_nodes m JOIN nodes n USING (key)
                                WHERE m.study = ? AND n.kind = 'case' GROUP BY n.status""", (study,)).fetchall())
    figures, manifest = figures_section(args.figures)
    total = sum(counts.values())
    status_line = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    note = "" if counts.get("done", 0) == total else (
        f'<p class="note">Not every case is finished ({status_line}): the fits and figures cover the finished ones.</p>')
    generated = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Triax report: {html.escape(study)}</title>
<style>{STYLE}</style></head><body>
<h1>Triax study report: {html.escape(study)}</h1>
<p>{total} triaxial tests ({html.escape(status_line)}). Results database <code>{html.escape(os.path.abspath(args.db))}</code>;
report written {generated}. Shear curves by Γ at σc = {manifest['sigma_c_pa'] / 1e3:g} kPa and by σc at
Γ = {manifest['gamma_j_m2']:g} J/m². Units: SI unless stated; strains are true strains, compression positive.</p>
{note}
<h2>Figures</h2>
{figures}
<h2>Fits</h2>
{fits_section(db, study)}
{trade_section(db, study)}
{lab_section(args.lab_calibration)}
{cases_section(db, study)}
<h2>Study definition</h2>
<p>From <code>{html.escape(description or '')}</code>:</p>
<pre>{html.escape(definition or '')}</pre>
</body></html>
"""
    partial = args.out + ".partial"
    with open(partial, "w", encoding="utf-8") as f:
        f.write(page)
    os.replace(partial, args.out)
    print(f"report {args.out} ({os.path.getsize(args.out) / 1e6:.1f} MB, "
          f"{sum('png' in m for m in manifest['figures'])} figures)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
