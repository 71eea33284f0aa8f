#!/usr/bin/env python3
"""Writes N small label maps for the batch benchmark: 122 x 101 x 30 voxels
of 3 mm (a thick-slice scan's segmentation), uint8 NIfTI, each with a few
overlapping ellipsoids (labels 1..5) placed by a seeded generator.

    python benches/make_small_volumes.py OUT_DIR [N=100]

Needs numpy and nibabel. Also writes OUT_DIR/list.txt for `surfcast batch`.
"""
import os
import sys

import nibabel as nib
import numpy as np


def volume(rng):
    shape = (122, 101, 30)
    x, y, z = np.meshgrid(*[np.arange(n) + 0.5 for n in shape], indexing="ij")
    labels = np.zeros(shape, np.uint8)
    for label in range(1, 6):
        c = rng.uniform([25, 20, 6], [97, 81, 24])
        r = rng.uniform([8, 8, 3], [30, 25, 9])
        inside = ((x - c[0]) / r[0]) ** 2 + ((y - c[1]) / r[1]) ** 2 + ((z - c[2]) / r[2]) ** 2 < 1
        labels[inside] = label
    return labels


def main():
    out = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(13)
    affine = np.diag([3.0, 3.0, 3.0, 1.0])
    names = []
    for i in range(n):
        path = os.path.join(out, f"small_{i:03d}.nii.gz")
        img = nib.Nifti1Image(volume(rng), affine)
        img.header.set_xyzt_units("mm")
        nib.save(img, path)
        names.append(path)
    with open(os.path.join(out, "list.txt"), "w") as f:
        f.write("".join(p + "\n" for p in names))
    print(f"wrote {n} volumes and {out}/list.txt")


if __name__ == "__main__":
    main()
