"""Runs the ParaView recipe of docs/output-format.md (RECIPE.py, extracted from the docs unchanged)
on CASE, as pvpython runs it, then checks what it shows at the last snapshot against CASE.h5 read
with h5py: every particle with its radius, the cell's edges, every intact bond and contact, the
pairs inside the cell (image (0, 0, 0)), the contacts' normal forces, and a picture saved.

usage: pvpython paraview_recipe.py RECIPE.py CASE PICTURE.png   (CASE: the .h5 path without .h5)
"""
import os
import runpy
import sys

import h5py
import numpy as np


RECIPE_NAMESPACE = {}


def main():
    recipe, case, picture = (os.path.abspath(a) for a in sys.argv[1:4])
    with h5py.File(case + ".h5", "r") as f:
        radii = f["particles/all/radius/value"][-1]
        edges = f["particles/all/box/edges/value"][-1]
        expected = {}
        for name in ("bonds", "contacts"):
            group = f["connectivity"][name]
            count = int(group["count"][-1])
            inside = int((group["image"][-1, :count] == 0).all(axis=1).sum())
            expected[name] = (count, inside)
        count = expected["contacts"][0]
        normal = np.linalg.norm(f["connectivity/contacts/normal_force"][-1, :count], axis=1)
    assert 0 < expected["bonds"][1] < expected["bonds"][0], expected  # a cemented case, some bonds across

    sys.argv = [recipe, case, picture]
    shown = RECIPE_NAMESPACE  # alive to the end of the process, as when the recipe runs alone
    shown.update(runpy.run_path(recipe, run_name="__main__"))
    strain = shown["strain"]

    def information(name):
        """What ParaView holds of one of the recipe's sources at the last snapshot (its data
        information: counts, bounds, array ranges; no copy of the data to this process)."""
        source = shown[name]
        source.UpdatePipeline(strain)
        return source.GetDataInformation()

    particles = information("particles")
    assert particles.GetNumberOfPoints() == len(radii), (particles.GetNumberOfPoints(), len(radii))
    radius_range = particles.GetPointDataInformation().GetArrayInformation("radius").GetComponentRange(0)
    assert np.allclose(radius_range, (radii.min(), radii.max()), rtol=1e-15), (radius_range, radii.min(), radii.max())
    cell = information("cell")
    assert cell.GetNumberOfCells() == 1
    assert np.allclose(np.array(cell.GetBounds())[1::2], edges, rtol=1e-15, atol=0), (cell.GetBounds(), edges)
    for name in ("bonds", "contacts"):
        count, inside = expected[name]
        assert information(name).GetNumberOfCells() == count, (name, information(name).GetNumberOfCells(), count)
        drawn = information("inner_" + name).GetNumberOfCells()
        assert drawn == inside, (name, drawn, inside)
    force_range = information("contacts").GetCellDataInformation().GetArrayInformation("normal_force").GetComponentRange(-1)
    assert np.allclose(force_range, (normal.min(), normal.max()), rtol=1e-12), (force_range, normal.min(), normal.max())
    with open(picture, "rb") as png:
        assert png.read(8) == b"\x89PNG\r\n\x1a\n", picture
    print(f"ParaView recipe at εa = {strain:.4f}: {len(radii)} particles, cell {edges} m, "
          f"{expected['bonds'][0]} bonds ({expected['bonds'][1]} inside the cell), "
          f"{expected['contacts'][0]} contacts ({expected['contacts'][1]} inside); wrote {picture}")


if __name__ == "__main__":
    # No sys.exit(): under pvpython, leaving by SystemExit tears the render window down in an order
    # that gives GLXBadContext (exit status 1) after every check passed. A failed check raises.
    main()
