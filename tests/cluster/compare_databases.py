#!/usr/bin/python3
"""Compares the results of two triax results databases, read with Python's own sqlite3.

compare_databases.py EXPECTED ACTUAL   exits 1 unless ACTUAL holds every result of EXPECTED, bit for bit:
    the study's nodes and their states, every case's parameters, summary and shear curve, the fits
    and the correlations. Where and when a node ran (host, times, wall seconds, attempts) is left
    out, since it differs between any two runs.
compare_databases.py --dump DB         prints every row of every table, for comparing a file with
    itself before and after an operation.
"""
import sqlite3
import sys

RESULTS = {
    "nodes": "SELECT n.key, n.kind, n.label, n.status, n.depends_on FROM nodes n JOIN study_nodes s USING (key) "
             "ORDER BY n.key",
    "cases": "SELECT key, density, confining_pressure_pa, bond_strength_j_m2, seed, particle_count, fidelity, "
             "shear_strain_rate, code_version, build_type FROM cases ORDER BY key",
    "case_summaries": "SELECT key, void_ratio_start_of_shear, bonds_created, bonds_broken, bonds_broken_before_peak, "
                      "bonds_broken_after_peak, peak_q_pa, peak_sigma1_pa, peak_sigma3_pa, peak_p_pa, "
                      "peak_axial_strain, critical_p_pa, critical_q_pa, critical_void_ratio, critical_q_slope_pa, "
                      "critical_e_slope, total_steps FROM case_summaries ORDER BY key",
    "case_curves": "SELECT * FROM case_curves ORDER BY key, row",
    "fits": "SELECT fit_kind, density, bond_strength, parameter, value, standard_error, r_squared, n, details_json "
            "FROM fits ORDER BY fit_kind, density, bond_strength, parameter",
    "correlations": "SELECT kind, density, form, coefficients_json, quality_json, chosen FROM correlations "
                    "ORDER BY kind, density, form",
}


def connect(path):
    return sqlite3.connect(f"file:{path}?mode=ro", uri=True)


def dump(path):
    db = connect(path)
    tables = [row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
    for table in tables:
        for row in db.execute(f'SELECT * FROM "{table}" ORDER BY 1'):
            print(table, repr(row))


def compare(expected_path, actual_path):
    expected, actual = connect(expected_path), connect(actual_path)
    failures = 0
    for name, sql in RESULTS.items():
        want, got = expected.execute(sql).fetchall(), actual.execute(sql).fetchall()
        if name in ("nodes", "cases") and not want:
            print(f"{expected_path} has no {name}: nothing to compare with")
            failures += 1
        if want != got:
            failures += 1
            print(f"{name}: {len(want)} rows expected, {len(got)} found; first difference:")
            for a, b in zip(want + [None] * len(got), got + [None] * len(want)):
                if a != b:
                    print(f"  expected {a}\n  found    {b}")
                    break
        else:
            print(f"{name}: {len(got)} rows equal")
    done = actual.execute("SELECT count(*) FROM nodes WHERE kind = 'case' AND status <> 'done'").fetchone()[0]
    if done:
        print(f"{actual_path}: {done} cases not done")
        failures += 1
    return failures


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--dump":
        dump(sys.argv[2])
        sys.exit(0)
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(1 if compare(sys.argv[1], sys.argv[2]) else 0)
