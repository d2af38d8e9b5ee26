#!/usr/bin/python3
"""Plot the normal force against the overlap from the CSV of `triax contact-curve`.

usage: contact_curve.py CURVE.csv OUT.png

Points are coloured by contact state (hertz, bonded, broken); the path is drawn in order, so
loading, unloading and reloading show as one curve where there is no hysteresis.
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

STATE_COLOURS = {"hertz": "tab:blue", "bonded": "tab:orange", "broken": "tab:grey"}


def read_curve(path):
    overlap, force, state = [], [], []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            overlap.append(float(row["overlap_m"]))
            force.append(float(row["normal_force_N"]))
            state.append(row["state"])
    return overlap, force, state


def main(argv):
    if len(argv) != 3:
        sys.stderr.write(__doc__)
        return 2
    csv_path, png_path = argv[1], argv[2]
    overlap, force, state = read_curve(csv_path)
    if not overlap:
        sys.stderr.write(f"{csv_path}: no rows\n")
        return 1
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot([a * 1e9 for a in overlap], [f * 1e3 for f in force], color="0.8", linewidth=0.8, zorder=1)
    for name, colour in STATE_COLOURS.items():
        xs = [a * 1e9 for a, s in zip(overlap, state) if s == name]
        ys = [f * 1e3 for f, s in zip(force, state) if s == name]
        if xs:
            ax.scatter(xs, ys, s=4, color=colour, label=name, zorder=2)
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.axvline(0.0, color="black", linewidth=0.5)
    ax.set_xlabel("overlap α (nm), > 0 pressed")
    ax.set_ylabel("normal force Fn (mN), > 0 repulsive")
    ax.set_title("triax contact-curve")
    ax.legend(title="state", markerscale=3)
    ax.grid(True, linewidth=0.3)
    fig.tight_layout()
    # Save beside the target, then rename: no half-written image is left behind.
    root, ext = os.path.splitext(png_path)
    partial = f"{root}.partial-{os.getpid()}{ext or '.png'}"
    try:
        fig.savefig(partial, dpi=150)
        os.replace(partial, png_path)
    finally:
        if os.path.exists(partial):
            os.remove(partial)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
