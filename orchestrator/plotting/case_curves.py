#!/usr/bin/python3
"""Shear curves of triaxial tests from their HDF5 files (docs/output-format.md), drawn by the study
figures' own shear panels (study_figures.shear_panels): q, q/p′, εv, e, intact bonds (cemented
cases) and contacts against εa in %, one line per file. Also prints the servo's tracking of the
lateral stress.

usage: case_curves.py CASE.h5 [CASE.h5 ...] --out FIGURE.png   (an .svg is written beside it)
"""
import argparse
import os
import sys

import h5py
import numpy as np

import study_figures


def text(value):
    return value.decode() if isinstance(value, bytes) else str(value)


def shear_rows(path):
    """The shear rows of one case file: (label, σc in Pa, columns by name)."""
    with h5py.File(path, "r") as f:
        o = f["observables"]
        names = [text(n) for n in o.attrs["stage_names"]]
        if "shear" not in names:
            raise SystemExit(f"{path}: no shear rows (the case stopped before its shear)")
        shear = o["stage/value"][:] == names.index("shear")
        columns = {text(name): o[text(name)]["value"][:][shear] for name in o.attrs["columns"]}
        label = text(f["parameters"].attrs.get("name", os.path.basename(path)))
        sigma_c = float(f["parameters"].attrs["confining_pressure"])
    return label, sigma_c, columns


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    drawn = []
    for path in args.files:
        label, sigma_c, c = shear_rows(path)
        curve = {"axial_strain": c["axial_strain"], "q": c["q"], "p": c["p"],
                 "volumetric_strain": c["volumetric_strain"], "void_ratio": c["void_ratio"],
                 "bonds": c["bonds_intact"], "contacts": c["contacts"]}
        drawn.append(({"label": label, "sigma_c": sigma_c}, curve))
        after = c["axial_strain"] > 0.005
        lateral = np.concatenate([(c["sigma_x"][after] - sigma_c) / sigma_c, (c["sigma_y"][after] - sigma_c) / sigma_c])
        if lateral.size:
            print(f"{label}: lateral stress vs σc after εa = 0.5%: RMS {np.sqrt(np.mean(lateral**2)):.4%}, "
                  f"worst {np.max(np.abs(lateral)):.4%} over {after.sum()} rows")
    colours = study_figures.ordered_colours(range(len(drawn)), "viridis", 0.72)
    order = {id(case): k for k, (case, _) in enumerate(drawn)}
    title = drawn[0][0]["label"] if len(drawn) == 1 else f"{len(drawn)} cases"
    title += f", σc = {drawn[0][0]['sigma_c'] / 1e3:g} kPa" if len(drawn) == 1 else ""
    fig, _ = study_figures.shear_panels(drawn, lambda case: case["label"], lambda case: colours[order[id(case)]], title)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    name = os.path.splitext(os.path.basename(args.out))[0]
    png, svg = study_figures.save(fig, out_dir, name)
    print(f"wrote {os.path.join(out_dir, png)} and {svg}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
