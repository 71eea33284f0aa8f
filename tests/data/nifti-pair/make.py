"""Writes the two-file NIfTI and Analyze 7.5 files that tests/nifti_pair.rs
reads, each with a single-file NIfTI twin, made by nibabel: a 14 x 12 x 9
label map whose objects tell left from right, anterior from posterior and
up from down (a ball at the left, front, top corner; a bar along the
right side; a plate at the bottom), and a 16-bit scan.

    pip install nibabel==5.5.0 numpy
    python tests/data/nifti-pair/make.py

- labels.nii.gz: the twin of the label maps: RAS storage, voxels of 2 x 1
  x 3 mm, uint8, as one file.
- pair1.hdr + pair1.img: the same as a NIfTI-1 pair (magic ni1).
- pair2.hdr.gz + pair2.img.gz: the same as a NIfTI-2 pair, both gzipped,
  int16.
- pair_be.hdr + pair_be.img: a NIfTI-1 pair in big-endian byte order,
  with the axes permuted (the affine says so: LIA storage).
- analyze.hdr + analyze.img: Analyze 7.5 (no magic, no transform), the
  voxels stored radiologically (x from right to left), as SPM wrote them.
- spm.hdr + spm.img: the scan as SPM2 Analyze, int16 with the scale factor
  0.5 (funused1) and the offset -1024 (funused2); its twin scan.nii.gz
  holds the scaled values as float32, as nibabel reads them.

Not part of the test command: the files are committed.
"""
import os

import nibabel as nib
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
NX, NY, NZ = 14, 12, 9
ZOOMS = (2.0, 1.0, 3.0)


def out(name):
    return os.path.join(HERE, name)


def labels():
    """The labels, RAS-stored: i grows towards the patient's right, j
    anterior, k superior."""
    i, j, k = np.meshgrid(np.arange(NX), np.arange(NY), np.arange(NZ), indexing="ij")
    d = np.zeros((NX, NY, NZ), np.uint8)
    ball = ((i - 3) * 2.0) ** 2 + ((j - 8) * 1.0) ** 2 + ((k - 6) * 3.0) ** 2 <= 5.0**2
    d[ball] = 1
    d[(i >= 11) & (j >= 2) & (j <= 9) & (k >= 2) & (k <= 6)] = 2
    d[(k == 0) & (i >= 2) & (i <= 11) & (j >= 1)] = 3
    return d


def ras_affine():
    a = np.diag(ZOOMS + (1.0,))
    a[:3, 3] = (-13.0, -6.0, -12.0)
    return a


def main():
    d = labels()
    aff = ras_affine()
    nib.save(nib.Nifti1Image(d, aff), out("labels.nii.gz"))
    nib.save(nib.Nifti1Pair(d, aff), out("pair1.hdr"))
    nib.save(nib.Nifti2Pair(d.astype(np.int16), aff), out("pair2.img.gz"))

    # LIA storage: file axis 0 = L (RAS -x), axis 1 = I (-z), axis 2 = A (+y).
    lia = d[::-1, :, ::-1].transpose(0, 2, 1)
    lia_aff = np.zeros((4, 4))
    lia_aff[0, 0] = -ZOOMS[0]
    lia_aff[2, 1] = -ZOOMS[2]
    lia_aff[1, 2] = ZOOMS[1]
    lia_aff[3, 3] = 1.0
    # The same world box: voxel (0, 0, 0) is the RAS voxel (NX-1, 0, NZ-1).
    lia_aff[:3, 3] = aff[:3, :3] @ np.array([NX - 1, 0, NZ - 1]) + aff[:3, 3]
    # nibabel saves in the machine's byte order: the header is swapped and
    # the voxels written here.
    be = nib.Nifti1Pair(lia.astype(np.int16), lia_aff)
    be.header.set_data_dtype(np.int16)
    be.update_header()
    be.header.set_data_offset(0)
    with open(out("pair_be.hdr"), "wb") as f:
        f.write(be.header.as_byteswapped(">").binaryblock)
    with open(out("pair_be.img"), "wb") as f:
        f.write(lia.astype(">i2").tobytes(order="F"))
    back = nib.load(out("pair_be.hdr"))
    assert back.header.endianness == ">"
    assert np.array_equal(nib.as_closest_canonical(back).get_fdata(), d), "the big-endian pair reads back as the labels"

    # Analyze: no affine; nibabel, as SPM and FSL, reads x from right to
    # left, so the voxels are stored mirrored in x.
    an = nib.AnalyzeImage(d[::-1].copy(), None)
    an.header.set_zooms(ZOOMS)
    nib.save(an, out("analyze.hdr"))
    back = nib.load(out("analyze.hdr"))
    assert np.array_equal(nib.as_closest_canonical(back).get_fdata(), d), "Analyze reads back as the labels"

    # SPM2 Analyze with an explicit scale and offset, written field by field
    # (nibabel's save would choose its own scaling).
    i, j, k = np.meshgrid(np.arange(NX), np.arange(NY), np.arange(NZ), indexing="ij")
    raw = (2048 + 40 * i - 30 * j + 100 * k).astype(np.int16)
    hdr = nib.spm2analyze.Spm2AnalyzeHeader()
    hdr.set_data_shape(raw.shape)
    hdr.set_data_dtype(np.int16)
    hdr.set_zooms(ZOOMS)
    hdr["scl_slope"] = 0.5
    hdr["scl_inter"] = -1024.0
    with open(out("spm.hdr"), "wb") as f:
        f.write(hdr.binaryblock)
    with open(out("spm.img"), "wb") as f:
        f.write(raw[::-1].tobytes(order="F"))
    spm = nib.load(out("spm.hdr"))
    scan = np.asanyarray(spm.dataobj).astype(np.float32)
    assert np.allclose(nib.as_closest_canonical(spm).get_fdata(), raw * 0.5 - 1024.0)
    nib.save(nib.Nifti1Image(scan, spm.affine), out("scan.nii.gz"))


if __name__ == "__main__":
    main()
