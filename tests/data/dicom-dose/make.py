"""Writes the RT dose grids that tests/dicom_dose.rs reads, each with the
doses it must read as, computed here and written by nibabel as a NIfTI
twin (float32, Gy):

- ball.dcm: 32-bit unsigned, axial, 30 x 26 pixels of 2.5 x 2.0 mm (columns
  x rows), 20 planes 3 mm apart by a relative Grid Frame Offset Vector
  (0, 3, ...), Dose Grid Scaling 2.5E-05; the dose falls off linearly from
  a centre, 60 - 1.5 r Gy (r in mm), so that its 30 Gy isodose surface is
  a sphere of 20 mm;
- ball16.dcm: the same dose in 16 bits, 12 stored (scaling 0.02), its
  planes stored from the top down (offsets 0, -3, ...), the 4 bits past
  Bits Stored set (they must be dropped);
- absolute.dcm: ball.dcm's grid with the offsets given as the planes' z
  coordinates, as the standard allows for axial grids (twin: ball.nii.gz);
- coronal.dcm: a coronal grid (rows run from superior to inferior, planes
  from anterior to posterior), 24 x 20 pixels, 16 planes 2.5 mm apart;
- error.dcm: a dose difference (Dose Type ERROR), signed, 14 bits stored
  of 16 (the 2 past them set), -5 to 5 Gy;
- uneven.dcm, no_scaling.dcm: ball.dcm with one offset moved, and without
  Dose Grid Scaling (errors);
- study/: a planning CT under ball.dcm's dose (a body, and a bone rod
  through the dose), with ball.dcm beside it as RD.dcm.

expected.txt: per twin, the voxels at 30 Gy or over, and the largest dose.

    pip install pydicom==3.0.2 nibabel==5.5.0 numpy
    python tests/data/dicom-dose/make.py

Not part of the test command: the files are committed. Also writes the
seeds of the fuzz target dose (fuzz/seeds/dose).
"""
import os

import nibabel as nib
import numpy as np
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

HERE = os.path.dirname(os.path.abspath(__file__))
SEEDS = os.path.join(HERE, "../../../fuzz/seeds/dose")
RT_DOSE_STORAGE = "1.2.840.10008.5.1.4.1.1.481.2"
CT_STORAGE = "1.2.840.10008.5.1.4.1.1.2"
CENTRE = np.array([4.0, -3.0, 10.0])
FRAME_OF_REFERENCE = generate_uid()


def ball_dose(p):
    return np.maximum(0.0, 60.0 - 1.5 * np.linalg.norm(p - CENTRE, axis=-1))


def difference_dose(p):
    return 5.0 * np.sin(p[..., 0] / 9.0) * np.cos(p[..., 2] / 11.0)


class Grid:
    """A dose grid: plane f's first pixel at position + offsets[f] * normal
    (relative offsets), rows along `row`, columns along `col`."""

    def __init__(self, columns, rows, spacing, row, col, position, offsets):
        self.columns, self.rows = columns, rows
        self.dr, self.dc = spacing
        self.row, self.col = np.array(row, float), np.array(col, float)
        self.normal = np.cross(self.row, self.col)
        self.position = np.array(position, float)
        self.offsets = np.array(offsets, float)

    def points(self):
        """The pixel centres, LPS mm, as (frame, row, column, 3)."""
        f, r, c = np.meshgrid(np.arange(len(self.offsets)), np.arange(self.rows), np.arange(self.columns),
                              indexing="ij")
        return (self.position + self.offsets[f][..., None] * self.normal + c[..., None] * self.dc * self.row
                + r[..., None] * self.dr * self.col)

    def nifti(self, doses, path):
        """The doses (frame, row, column) as NIfTI, planes in order along
        the normal: voxel (i, j, k) at column i, row j, the k-th plane."""
        order = np.argsort(self.offsets)
        dz = self.offsets[order[1]] - self.offsets[order[0]]
        lps = np.eye(4)
        lps[:3, 0] = self.row * self.dc
        lps[:3, 1] = self.col * self.dr
        lps[:3, 2] = self.normal * dz
        lps[:3, 3] = self.position + self.offsets[order[0]] * self.normal
        ras = np.diag([-1.0, -1.0, 1.0, 1.0]) @ lps
        data = np.ascontiguousarray(np.transpose(doses[order], (2, 1, 0))).astype(np.float32)
        nib.save(nib.Nifti1Image(data, ras), path)


def meta(sop_class):
    m = FileMetaDataset()
    m.MediaStorageSOPClassUID = sop_class
    m.MediaStorageSOPInstanceUID = generate_uid()
    m.TransferSyntaxUID = ExplicitVRLittleEndian
    return m


def ds(value):
    return f"{value:.10g}"


def write_dose(grid, path, dose, scaling, bits=32, signed=False, stored=None, offsets=None, dose_type="PHYSICAL",
               extra_high_bits=0, with_scaling=True):
    """Writes the grid's dose (a function of LPS points) quantised by
    `scaling`; returns the doses stored (frame, row, column)."""
    m = meta(RT_DOSE_STORAGE)
    d = Dataset()
    d.file_meta = m
    d.SOPClassUID, d.SOPInstanceUID = m.MediaStorageSOPClassUID, m.MediaStorageSOPInstanceUID
    d.Modality = "RTDOSE"
    d.SeriesInstanceUID, d.FrameOfReferenceUID = generate_uid(), FRAME_OF_REFERENCE
    d.SeriesDescription = "Plan 1"
    d.ImagePositionPatient = [ds(v) for v in grid.position]
    d.ImageOrientationPatient = [ds(v) for v in list(grid.row) + list(grid.col)]
    d.PixelSpacing = [ds(grid.dr), ds(grid.dc)]
    d.NumberOfFrames = len(grid.offsets)
    d.GridFrameOffsetVector = [ds(v) for v in (grid.offsets if offsets is None else offsets)]
    d.FrameIncrementPointer = (0x3004, 0x000C)
    d.Rows, d.Columns = grid.rows, grid.columns
    d.SamplesPerPixel, d.PhotometricInterpretation = 1, "MONOCHROME2"
    stored = bits if stored is None else stored
    d.BitsAllocated, d.BitsStored, d.HighBit, d.PixelRepresentation = bits, stored, stored - 1, int(signed)
    d.DoseUnits, d.DoseType, d.DoseSummationType = "GY", dose_type, "PLAN"
    if with_scaling:
        d.DoseGridScaling = ds(scaling) if scaling != 2.5e-5 else "2.5E-05"
    raw = np.round(dose(grid.points()) / scaling).astype(np.int64)
    stored_doses = raw * scaling
    kind = {(32, False): "<u4", (32, True): "<i4", (16, False): "<u2", (16, True): "<i2"}[(bits, signed)]
    words = raw.astype(kind)
    if extra_high_bits:
        # Set bits past Bits Stored (over a two's complement value's own
        # within Bits Stored): a reader must drop them.
        unsigned = kind.replace("i", "u")
        high = np.array((((1 << extra_high_bits) - 1) << stored), dtype=unsigned)
        words = ((words.view(unsigned) & np.array((1 << stored) - 1, dtype=unsigned)) | high).view(kind)
    d.PixelData = words.tobytes()
    d.save_as(path, enforce_file_format=True)
    return stored_doses


def planning_ct(folder):
    """A planning CT under the dose: 40 x 32 pixels of 1.5 mm, 20 slices
    2 mm apart from (-26, -25, -10) (LPS mm); 40 HU inside an elliptic body
    (semi-axes 28 and 24 mm about the dose's centre), 1000 HU in a bone rod
    of radius 3 mm along z at x = 9, y = -3, -1000 HU outside."""
    os.makedirs(folder, exist_ok=True)
    series = generate_uid()
    x = -26.0 + 1.5 * np.arange(40)
    y = -25.0 + 1.5 * np.arange(32)
    xx, yy = np.meshgrid(x, y)
    hu = np.where(((xx - 4) / 28) ** 2 + ((yy + 3) / 24) ** 2 < 1, 40, -1000)
    hu = np.where((xx - 9) ** 2 + (yy + 3) ** 2 < 9, 1000, hu).astype("<i2")
    for k in range(20):
        m = meta(CT_STORAGE)
        d = Dataset()
        d.file_meta = m
        d.SOPClassUID, d.SOPInstanceUID = m.MediaStorageSOPClassUID, m.MediaStorageSOPInstanceUID
        d.Modality = "CT"
        d.SeriesInstanceUID, d.FrameOfReferenceUID = series, FRAME_OF_REFERENCE
        d.ImagePositionPatient = ["-26", "-25", ds(-10.0 + 2.0 * k)]
        d.ImageOrientationPatient = ["1", "0", "0", "0", "1", "0"]
        d.PixelSpacing = ["1.5", "1.5"]
        d.Rows, d.Columns = 32, 40
        d.SamplesPerPixel, d.PhotometricInterpretation = 1, "MONOCHROME2"
        d.BitsAllocated, d.BitsStored, d.HighBit, d.PixelRepresentation = 16, 16, 15, 1
        d.RescaleIntercept, d.RescaleSlope = "0", "1"
        d.PixelData = hu.tobytes()
        d.save_as(os.path.join(folder, f"ct{k:02d}.dcm"), enforce_file_format=True)


def main():
    lines = []

    def twin(grid, doses, name):
        grid.nifti(doses, os.path.join(HERE, name))
        lines.append(f"{name} {int((doses >= 30.0).sum())} {doses.max():.6f}")

    axial = Grid(30, 26, (2.0, 2.5), (1, 0, 0), (0, 1, 0), (-35.0, -28.0, -20.0), [3.0 * i for i in range(20)])
    twin(axial, write_dose(axial, os.path.join(HERE, "ball.dcm"), ball_dose, 2.5e-5), "ball.nii.gz")

    down = Grid(30, 26, (2.0, 2.5), (1, 0, 0), (0, 1, 0), (-35.0, -28.0, 37.0), [-3.0 * i for i in range(20)])
    doses = write_dose(down, os.path.join(HERE, "ball16.dcm"), ball_dose, 0.02, bits=16, stored=12,
                       extra_high_bits=4)
    twin(down, doses, "ball16.nii.gz")

    z = axial.position[2] + axial.offsets
    write_dose(axial, os.path.join(HERE, "absolute.dcm"), ball_dose, 2.5e-5, offsets=z)

    coronal = Grid(24, 20, (2.0, 2.0), (1, 0, 0), (0, 0, -1), (-24.0, -20.0, 30.0), [2.5 * i for i in range(16)])
    twin(coronal, write_dose(coronal, os.path.join(HERE, "coronal.dcm"), ball_dose, 1e-4), "coronal.nii.gz")

    diff = Grid(20, 18, (2.0, 2.0), (1, 0, 0), (0, 1, 0), (-20.0, -18.0, -10.0), [2.0 * i for i in range(12)])
    doses = write_dose(diff, os.path.join(HERE, "error.dcm"), difference_dose, 0.001, bits=16, signed=True,
                       stored=14, dose_type="ERROR", extra_high_bits=2)
    twin(diff, doses, "error.nii.gz")

    uneven = list(axial.offsets)
    uneven[7] += 1.0
    write_dose(axial, os.path.join(HERE, "uneven.dcm"), ball_dose, 2.5e-5, offsets=uneven)
    write_dose(axial, os.path.join(HERE, "no_scaling.dcm"), ball_dose, 2.5e-5, with_scaling=False)

    study = os.path.join(HERE, "study")
    planning_ct(study)
    write_dose(axial, os.path.join(study, "RD.dcm"), ball_dose, 2.5e-5)

    with open(os.path.join(HERE, "expected.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")

    os.makedirs(SEEDS, exist_ok=True)
    small = Grid(6, 5, (2.0, 2.5), (1, 0, 0), (0, 1, 0), (-5.0, -4.0, 0.0), [0.0, 3.0, 6.0])
    write_dose(small, os.path.join(SEEDS, "small32.dcm"), ball_dose, 1e-3)
    write_dose(small, os.path.join(SEEDS, "signed16.dcm"), difference_dose, 1e-3, bits=16, signed=True,
               dose_type="ERROR")


if __name__ == "__main__":
    main()
