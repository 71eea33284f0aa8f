"""A whole-body-sized label map from the shipped AAL atlas, for timing
surfcast on volumes of the size TotalSegmentator writes.

The 116 regions are renumbered 1..116 (uint8) and the atlas is resampled
by nearest neighbour to 512 x 512 x NZ (0.8 x 0.8 x 1 mm voxels), written
uncompressed (`.nii`) and gzipped (`.nii.gz`). Never commit the output.

    /tmp/peer-venv/bin/python benches/peers/whole_body_volume.py ../shared/data/aal.nii.gz 900 /tmp/big
    surfcast render /tmp/big/aal_512x512x900.nii --size 512 -v
"""
import sys

import nibabel as nib
import numpy as np


def main(atlas, nz, out_dir):
    a = np.asarray(nib.load(atlas).dataobj)
    values = np.unique(a)
    values = values[values != 0]
    lut = np.zeros(int(a.max()) + 1, np.uint8)
    lut[values] = np.arange(1, len(values) + 1)
    a = lut[a]
    shape = (512, 512, nz)
    index = [np.minimum(((np.arange(n) + 0.5) * a.shape[k] / n).astype(int), a.shape[k] - 1) for k, n in enumerate(shape)]
    b = a[np.ix_(*index)]
    image = nib.Nifti1Image(b, np.diag([0.8, 0.8, 1.0, 1.0]))
    for ext in ("nii", "nii.gz"):
        path = f"{out_dir}/aal_512x512x{nz}.{ext}"
        nib.save(image, path)
        print(path, b.shape, len(values), "labels")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
