"""Writes a synthetic radiotherapy study for the README's isodose picture:
the cranium label map (../shared/data/cranium_labels.scn: 1 skin, 2 bone)
as a DICOM series of 108 axial slices, and beside it RD.dcm, an RT dose
grid of a made-up three-beam plan (60 Gy at a target in the brain, 2.5 mm
grid, no dose outside the body), both in one Frame of Reference.

    pip install pydicom==3.0.2 numpy
    python assets/readme/plan.py OUT_FOLDER

Not a treatment plan: beams are straight bands with a flat top, attenuated
along their way. Nothing here runs in CI.
"""
import os
import sys

import numpy as np
from pydicom.dataset import Dataset
from pydicom.uid import generate_uid

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "../../tests/data/dicom-dose"))
import make  # noqa: E402  (the dose writer of the tests' fixtures)

DATA = os.path.join(os.path.dirname(__file__), "../../../shared/data")
DIMS = (256, 256, 108)
SPACING = (0.957031, 0.957031, 1.5)


def labels():
    raw = open(os.path.join(DATA, "cranium_labels.scn"), "rb").read()
    at = 0
    for _ in range(4):
        at = raw.index(b"\n", at) + 1
    bits = int(raw[:at].split(b"\n")[3])
    nx, ny, nz = DIMS
    kind = "<u1" if bits == 8 else "<u2"
    return np.frombuffer(raw[at:at + nx * ny * nz * bits // 8], kind).reshape(nz, ny, nx).astype("<u2")


def write_series(folder, volume):
    series = generate_uid()
    nx, ny, nz = DIMS
    for k in range(nz):
        m = make.meta(make.CT_STORAGE)
        d = Dataset()
        d.file_meta = m
        d.SOPClassUID, d.SOPInstanceUID = m.MediaStorageSOPClassUID, m.MediaStorageSOPInstanceUID
        d.Modality = "CT"
        d.SeriesInstanceUID, d.FrameOfReferenceUID = series, make.FRAME_OF_REFERENCE
        d.ImagePositionPatient = ["0", "0", make.ds(SPACING[2] * k)]
        d.ImageOrientationPatient = ["1", "0", "0", "0", "1", "0"]
        d.PixelSpacing = [make.ds(SPACING[1]), make.ds(SPACING[0])]
        d.Rows, d.Columns = ny, nx
        d.SamplesPerPixel, d.PhotometricInterpretation = 1, "MONOCHROME2"
        d.BitsAllocated, d.BitsStored, d.HighBit, d.PixelRepresentation = 16, 16, 15, 0
        d.PixelData = volume[k].tobytes()
        d.save_as(os.path.join(folder, f"ct{k:03d}.dcm"), enforce_file_format=True)


def main(folder):
    os.makedirs(folder, exist_ok=True)
    body = labels()
    write_series(folder, body)
    target = np.array([100.0, 110.0, 105.0])
    beams = [np.array(v, float) / np.linalg.norm(v) for v in ([1, 0, 0], [-1, 0.3, 0], [0, -1, 0.2])]

    def plan(p):
        rel = p - target
        total = np.zeros(p.shape[:-1])
        for b in beams:
            along = rel @ b
            perp = np.linalg.norm(rel - along[..., None] * b, axis=-1)
            total += np.exp(-(np.maximum(perp - 14.0, 0) ** 2) / 32.0) * np.exp(-0.004 * (130.0 + along))
        idx = np.round(p / np.array(SPACING)).astype(int)
        for a, n in enumerate(DIMS):
            idx[..., a] = np.clip(idx[..., a], 0, n - 1)
        inside = body[idx[..., 2], idx[..., 1], idx[..., 0]] > 0
        return np.where(inside, 60.0 * total / (3 * np.exp(-0.004 * 130.0)), 0.0)

    grid = make.Grid(100, 100, (2.5, 2.5), (1, 0, 0), (0, 1, 0), (0.0, 0.0, 0.0), [2.5 * i for i in range(66)])
    make.write_dose(grid, os.path.join(folder, "RD.dcm"), plan, 1e-5)


if __name__ == "__main__":
    main(sys.argv[1])
