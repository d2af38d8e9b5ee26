#!/usr/bin/python3
"""Shear curves of triaxial tests from their HDF5 files (docs/output-format.md): q, εv, void ratio
and bonds against εa, one line per file. Also prints the servo's tracking of the lateral stress.

usage: case_curves.py CASE.h5 [CASE.h5 ...] --out FIGURE.png   (an .svg is written beside it)
"""
import argparse
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def shear_rows(path):
    with h5py.File(path, "r") as f:
        o = f["observables"]
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in o.attrs["stage_names"]]
        stage = o["stage/value"][:]
        shear = stage == names.index("shear")
        columns = {name: o[name]["value"][:][shear] for name in o.attrs["columns"]}
        label = f["parameters"].attrs.get("name", os.path.basename(path))
        sigma_c = float(f["parameters"].attrs["confining_pressure"])
        all_rows = {name: o[name]["value"][:] for name in ("p", "sigma_x", "sigma_y", "sigma_z")}
        all_rows["stage"] = stage
        all_rows["step"] = o["stage/step"][:]
        all_rows["stage_names"] = names
    if isinstance(label, bytes):
        label = label.decode()
    return str(label), sigma_c, columns, all_rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
    for path in args.files:
        label, sigma_c, c, _ = shear_rows(path)
        ea = c["axial_strain"]
        axes[0, 0].plot(ea, c["q"] / 1e3, label=label)
        axes[0, 1].plot(ea, c["volumetric_strain"], label=label)
        axes[1, 0].plot(ea, c["void_ratio"], label=label)
        axes[1, 1].plot(ea, c["bonds_intact"], label=label + " bonds")
        axes[1, 1].plot(ea, c["contacts"], "--", label=label + " contacts")
        after = ea > 0.005
        lateral = np.concatenate([(c["sigma_x"][after] - sigma_c) / sigma_c, (c["sigma_y"][after] - sigma_c) / sigma_c])
        print(f"{label}: lateral stress vs σc after εa = 0.5%: RMS {np.sqrt(np.mean(lateral**2)):.4%}, "
              f"worst {np.max(np.abs(lateral)):.4%} over {after.sum()} rows")
    axes[0, 0].set_ylabel("deviator stress q (kPa)")
    axes[0, 1].set_ylabel("volumetric strain εv (contraction +)")
    axes[1, 0].set_ylabel("void ratio e")
    axes[1, 1].set_ylabel("count")
    for ax in axes.flat:
        ax.set_xlabel("axial strain εa")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    tmp = args.out + ".tmp.png"
    fig.savefig(tmp, dpi=150)
    os.replace(tmp, args.out)
    fig.savefig(os.path.splitext(args.out)[0] + ".svg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
