"""Writes the RT structure sets that tests/rtstruct.rs reads, each in the
folder of the small CT series it is drawn on, with the label map it must
read as, rasterised here independently (numpy's even-odd test of each
pixel centre against each polygon), as a NIfTI twin:

- axial/: a 40 x 36 x 24 CT (0.9 x 0.8 mm pixels, 1.5 mm slices, axial,
  written top slice first) and rs.dcm: BODY (ROI 1, EXTERNAL, an ellipse
  on every slice), Ball (ROI 2, a sphere of 48-gons, and a POINT marker
  that encloses nothing), Ring (ROI 7, an annulus: an outer and an inner
  polygon on each slice), Empty (ROI 9, no contour), and one BODY polygon
  beyond the series' slices;
- coronal/: a 32 x 20 x 16 CT in coronal slices (rows run from superior to
  inferior) and rs.dcm: BODY and Ball again;
- dose.dcm: an RT dose grid (32-bit) in the axial CT's Frame of Reference,
  which a folder lists beside the CT.

Also the seeds of the fuzz target rtstruct (fuzz/seeds/rtstruct): small
structure sets on the axial CT's grid, which the target draws them on.

labels.nii.gz beside each: the structures drawn larger first, so that the
smaller one shows where two overlap; expected.txt: the voxels where they
overlap, and the polygons drawn.

    pip install pydicom==3.0.2 nibabel==5.5.0 numpy
    python tests/data/dicom-rtstruct/make.py

Not part of the test command: the files are committed.
"""
import os

import nibabel as nib
import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.sequence import Sequence
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

HERE = os.path.dirname(os.path.abspath(__file__))
CT_STORAGE = "1.2.840.10008.5.1.4.1.1.2"
RT_STRUCTURE_SET_STORAGE = "1.2.840.10008.5.1.4.1.1.481.3"


def meta(sop_class, sop_uid):
    m = FileMetaDataset()
    m.MediaStorageSOPClassUID = sop_class
    m.MediaStorageSOPInstanceUID = sop_uid
    m.TransferSyntaxUID = ExplicitVRLittleEndian
    return m


class Series:
    """A CT series' geometry: slice k's first pixel at origin + k * dz *
    normal, rows along `row`, columns along `col`."""

    def __init__(self, columns, rows, slices, spacing, dz, row, col, origin):
        self.columns, self.rows, self.slices = columns, rows, slices
        self.dr, self.dc = spacing
        self.dz = dz
        self.row, self.col = np.array(row, float), np.array(col, float)
        self.normal = np.cross(self.row, self.col)
        self.origin = np.array(origin, float)
        self.study, self.series, self.frame = generate_uid(), generate_uid(), generate_uid()
        self.sops = [generate_uid() for _ in range(slices)]

    def position(self, k):
        return self.origin + k * self.dz * self.normal

    def write(self, folder):
        rng = np.random.default_rng(3)
        for k in reversed(range(self.slices)):
            ds = Dataset()
            ds.file_meta = meta(CT_STORAGE, self.sops[k])
            ds.SOPClassUID, ds.SOPInstanceUID = CT_STORAGE, self.sops[k]
            ds.Modality = "CT"
            ds.PatientName, ds.PatientID = "Phantom^RT", "rt-1"
            ds.StudyInstanceUID, ds.SeriesInstanceUID = self.study, self.series
            ds.FrameOfReferenceUID = self.frame
            ds.SeriesDescription = "phantom CT"
            ds.InstanceNumber = k + 1
            ds.ImagePositionPatient = [f"{x:.4f}" for x in self.position(k)]
            ds.ImageOrientationPatient = [f"{x:g}" for x in list(self.row) + list(self.col)]
            ds.PixelSpacing = [f"{self.dr:g}", f"{self.dc:g}"]
            ds.SliceThickness = f"{self.dz:g}"
            ds.Rows, ds.Columns = self.rows, self.columns
            ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
            ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
            ds.RescaleIntercept, ds.RescaleSlope = "-1024", "1"
            ds.PixelData = rng.integers(0, 2000, (self.rows, self.columns)).astype("<i2").tobytes()
            ds.save_as(os.path.join(folder, f"ct{k:03d}.dcm"), enforce_file_format=True)

    def pixels(self, points):
        """Points (n x 3, LPS mm) as (column, row) pixel coordinates on the
        nearest slice, and that slice (None beyond half a spacing)."""
        d = points @ self.normal
        k = int(round((d.mean() - self.origin @ self.normal) / self.dz))
        if not 0 <= k < self.slices:
            return None, None
        off = points - self.position(k)
        return np.stack([off @ self.row / self.dc, off @ self.col / self.dr], 1), k

    def nifti(self, labels, path):
        """The label map (slice, row, column) as NIfTI, voxel (i, j, k) at
        column i, row j, slice k."""
        lps = np.eye(4)
        lps[:3, 0] = self.row * self.dc
        lps[:3, 1] = self.col * self.dr
        lps[:3, 2] = self.normal * self.dz
        lps[:3, 3] = self.origin
        ras = np.diag([-1.0, -1.0, 1.0, 1.0]) @ lps
        data = np.ascontiguousarray(np.transpose(labels, (2, 1, 0))).astype(np.uint8)
        nib.save(nib.Nifti1Image(data, ras), path)


def polygon_mask(uv, columns, rows):
    """The pixel centres inside polygon uv by the even-odd rule: a centre
    on an edge is inside where the polygon lies to its right."""
    x, y = np.meshgrid(np.arange(columns, dtype=float), np.arange(rows, dtype=float))
    inside = np.zeros((rows, columns), bool)
    n = len(uv)
    for a in range(n):
        (xa, ya), (xb, yb) = uv[a], uv[(a + 1) % n]
        crosses = (ya <= y) != (yb <= y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (xc <= x)
    return inside


def circle(centre, radius, normal_axis_value, series, n=48, phase=0.3):
    """A circle of n vertices in the slice plane through `centre`."""
    t = phase + 2 * np.pi * np.arange(n) / n
    pts = np.array(centre, float)[None, :] + radius * (
        np.cos(t)[:, None] * series.row[None, :] + np.sin(t)[:, None] * series.col[None, :]
    )
    return pts


def contour_item(points, kind="CLOSED_PLANAR", sop=None):
    c = Dataset()
    c.ContourGeometricType = kind
    c.NumberOfContourPoints = len(points)
    c.ContourData = [f"{v:.4f}" for v in np.asarray(points).ravel()]
    if sop is not None:
        img = Dataset()
        img.ReferencedSOPClassUID, img.ReferencedSOPInstanceUID = CT_STORAGE, sop
        c.ContourImageSequence = Sequence([img])
    return c


def write_rtstruct(series, structures, path):
    """structures: (number, name, colour, interpreted type, [(kind, points)])."""
    ds = Dataset()
    sop = generate_uid()
    ds.file_meta = meta(RT_STRUCTURE_SET_STORAGE, sop)
    ds.SOPClassUID, ds.SOPInstanceUID = RT_STRUCTURE_SET_STORAGE, sop
    ds.Modality = "RTSTRUCT"
    ds.PatientName, ds.PatientID = "Phantom^RT", "rt-1"
    ds.StudyInstanceUID, ds.SeriesInstanceUID = series.study, generate_uid()
    ds.SeriesDescription = "phantom structures"
    ds.StructureSetLabel = "PHANTOM"
    series_item = Dataset()
    series_item.SeriesInstanceUID = series.series
    series_item.ContourImageSequence = Sequence(
        [Dataset() for _ in series.sops]
    )
    for item, s in zip(series_item.ContourImageSequence, series.sops):
        item.ReferencedSOPClassUID, item.ReferencedSOPInstanceUID = CT_STORAGE, s
    study_item = Dataset()
    study_item.ReferencedSOPClassUID = "1.2.840.10008.3.1.2.3.1"
    study_item.ReferencedSOPInstanceUID = series.study
    study_item.RTReferencedSeriesSequence = Sequence([series_item])
    frame_item = Dataset()
    frame_item.FrameOfReferenceUID = series.frame
    frame_item.RTReferencedStudySequence = Sequence([study_item])
    ds.ReferencedFrameOfReferenceSequence = Sequence([frame_item])
    rois, contours, observations = [], [], []
    for number, name, colour, kind, polys in structures:
        roi = Dataset()
        roi.ROINumber, roi.ReferencedFrameOfReferenceUID, roi.ROIName = number, series.frame, name
        roi.ROIGenerationAlgorithm = "MANUAL"
        rois.append(roi)
        rc = Dataset()
        rc.ReferencedROINumber = number
        rc.ROIDisplayColor = list(colour)
        if polys:
            rc.ContourSequence = Sequence([contour_item(p, k) for k, p in polys])
        contours.append(rc)
        ob = Dataset()
        ob.ObservationNumber, ob.ReferencedROINumber, ob.RTROIInterpretedType = number, number, kind
        ob.ROIInterpreter = ""
        observations.append(ob)
    ds.StructureSetROISequence = Sequence(rois)
    ds.ROIContourSequence = Sequence(contours)
    ds.RTROIObservationsSequence = Sequence(observations)
    ds.save_as(path, enforce_file_format=True)


def expected(series, structures, folder):
    """The label map the structure set must read as, and what it says."""
    masks = {}
    drawn = 0
    for number, _, _, _, polys in structures:
        m = np.zeros((series.slices, series.rows, series.columns), bool)
        for kind, pts in polys:
            if kind != "CLOSED_PLANAR":
                continue
            uv, k = series.pixels(np.asarray(pts))
            if uv is None:
                continue
            drawn += 1
            m[k] ^= polygon_mask(uv, series.columns, series.rows)
        masks[number] = m
    order = sorted(masks, key=lambda n: (-masks[n].sum(), [s[0] for s in structures].index(n)))
    labels = np.zeros((series.slices, series.rows, series.columns), np.uint16)
    overlaps = 0
    for n in order:
        overlaps += int((masks[n] & (labels != 0)).sum())
        labels[masks[n]] = n
    series.nifti(labels, os.path.join(folder, "labels.nii.gz"))
    with open(os.path.join(folder, "expected.txt"), "w") as f:
        f.write(f"overlaps {overlaps}\npolygons {drawn}\n")
        for n in masks:
            f.write(f"voxels {n} {int((labels == n).sum())}\n")
    return labels


def axial():
    folder = os.path.join(HERE, "axial")
    os.makedirs(folder, exist_ok=True)
    s = Series(40, 36, 24, (0.8, 0.9), 1.5, (1, 0, 0), (0, 1, 0), (-17.3, -13.9, -20.0))
    s.write(folder)
    body, ball, ring = [], [], []
    centre_of = lambda k: s.position(k) + 0.5 * (s.columns - 1) * s.dc * s.row + 0.5 * (s.rows - 1) * s.dr * s.col
    for k in range(s.slices):
        c = centre_of(k)
        t = 0.1 + 2 * np.pi * np.arange(64) / 64
        body.append(("CLOSED_PLANAR", c + (15.3 * np.cos(t))[:, None] * s.row + (12.6 * np.sin(t))[:, None] * s.col))
    ball_centre = centre_of(11) + 4.1 * s.row - 2.2 * s.col + 0.4 * s.normal
    for k in range(s.slices):
        h = (s.position(k) - ball_centre) @ s.normal
        if abs(h) < 8.0:
            r = np.sqrt(64.0 - h * h)
            ball.append(("CLOSED_PLANAR", circle(ball_centre + h * s.normal, r, None, s)))
    ball.append(("POINT", (ball_centre + 0.0 * s.normal)[None, :]))
    for k in range(3, 10):
        c = centre_of(k) - 7.3 * s.row + 3.1 * s.col
        ring.append(("CLOSED_PLANAR", circle(c, 5.7, None, s, n=40)))
        ring.append(("CLOSED_PLANAR", circle(c, 2.6, None, s, n=24, phase=0.05)))
    # A BODY polygon two slices beyond the series: passed over.
    beyond = centre_of(0) - 3.0 * s.dz * s.normal
    body.append(("CLOSED_PLANAR", circle(beyond, 5.0, None, s)))
    structures = [
        (1, "BODY", (255, 200, 160), "EXTERNAL", body),
        (2, "Ball", (250, 250, 225), "ORGAN", ball),
        (7, "Ring", (90, 140, 230), "ORGAN", ring),
        (9, "Empty", (0, 255, 0), "ORGAN", []),
    ]
    write_rtstruct(s, structures, os.path.join(folder, "rs.dcm"))
    expected(s, structures, folder)


def coronal():
    folder = os.path.join(HERE, "coronal")
    os.makedirs(folder, exist_ok=True)
    # Rows run left (x+), columns from superior to inferior (z-): coronal
    # slices, stacked along -y (anterior).
    s = Series(32, 20, 16, (1.2, 0.7), 1.1, (1, 0, 0), (0, 0, -1), (-10.5, 6.0, 12.0))
    s.write(folder)
    body, ball = [], []
    centre_of = lambda k: s.position(k) + 0.5 * (s.columns - 1) * s.dc * s.row + 0.5 * (s.rows - 1) * s.dr * s.col
    for k in range(1, s.slices - 1):
        c = centre_of(k)
        t = 0.2 + 2 * np.pi * np.arange(50) / 50
        body.append(("CLOSED_PLANAR", c + (10.2 * np.cos(t))[:, None] * s.row + (10.7 * np.sin(t))[:, None] * s.col))
    ball_centre = centre_of(8) + 2.3 * s.row + 1.7 * s.col
    for k in range(s.slices):
        h = (s.position(k) - ball_centre) @ s.normal
        if abs(h) < 5.5:
            ball.append(("CLOSED_PLANAR", circle(ball_centre + h * s.normal, np.sqrt(5.5**2 - h * h), None, s)))
    structures = [
        (1, "BODY", (255, 200, 160), "EXTERNAL", body),
        (2, "Ball", (250, 250, 225), "ORGAN", ball),
    ]
    write_rtstruct(s, structures, os.path.join(folder, "rs.dcm"))
    expected(s, structures, folder)


def dose():
    """dose.dcm: an RT dose grid (32 bits a pixel, 10 frames placed by the
    Grid Frame Offset Vector), as planning systems export it beside the CT."""
    m = meta("1.2.840.10008.5.1.4.1.1.481.2", generate_uid())
    d = Dataset()
    d.file_meta = m
    d.SOPClassUID, d.SOPInstanceUID = m.MediaStorageSOPClassUID, m.MediaStorageSOPInstanceUID
    d.Modality = "RTDOSE"
    # In the axial CT's Frame of Reference, as a plan's dose is.
    frame = pydicom.dcmread(os.path.join(HERE, "axial", "ct000.dcm")).FrameOfReferenceUID
    d.SeriesInstanceUID, d.FrameOfReferenceUID = generate_uid(), frame
    d.ImagePositionPatient = ["-15", "-12", "-18"]
    d.ImageOrientationPatient = ["1", "0", "0", "0", "1", "0"]
    d.PixelSpacing = ["2.5", "2.5"]
    d.NumberOfFrames = 10
    d.GridFrameOffsetVector = [f"{3.0 * i:g}" for i in range(10)]
    d.FrameIncrementPointer = (0x3004, 0x000C)
    d.Rows, d.Columns = 12, 14
    d.SamplesPerPixel, d.PhotometricInterpretation = 1, "MONOCHROME2"
    d.BitsAllocated, d.BitsStored, d.HighBit, d.PixelRepresentation = 32, 32, 31, 0
    d.DoseUnits, d.DoseType, d.DoseSummationType, d.DoseGridScaling = "GY", "PHYSICAL", "PLAN", "0.0001"
    z, y, x = np.mgrid[0:10, 0:12, 0:14]
    gy = 60.0 * np.exp(-((x - 7) ** 2 + (y - 6) ** 2) / 20.0 - (z - 5) ** 2 / 8.0)
    d.PixelData = (gy / 0.0001).astype("<u4").tobytes()
    d.save_as(os.path.join(HERE, "dose.dcm"), enforce_file_format=True)


def seeds():
    folder = os.path.join(HERE, "..", "..", "..", "fuzz", "seeds", "rtstruct")
    os.makedirs(folder, exist_ok=True)
    s = Series(40, 36, 24, (0.8, 0.9), 1.5, (1, 0, 0), (0, 1, 0), (-17.3, -13.9, -20.0))
    centre = s.position(0) + 16.0 * s.row + 14.0 * s.col
    disc = lambda k, r, n: circle(centre + k * s.dz * s.normal, r, None, s, n=n)
    small = [
        (1, "A", (255, 0, 0), "EXTERNAL", [("CLOSED_PLANAR", disc(k, 9.0, 8)) for k in (3, 4, 5)]),
        (2, "B", (0, 255, 0), "ORGAN", [("CLOSED_PLANAR", disc(4, 6.0, 6)), ("CLOSED_PLANAR", disc(4, 2.0, 4))]),
    ]
    write_rtstruct(s, small, os.path.join(folder, "small.dcm"))
    odd = [
        (300, "C", (0, 0, 255), "ORGAN", [("POINT", centre[None, :]), ("CLOSED_PLANAR", disc(30, 4.0, 5))]),
        (70000, "D", (9, 9, 9), "ORGAN", [("CLOSED_PLANAR", disc(2, 5.0, 3)), ("OPEN_PLANAR", disc(2, 5.0, 3))]),
    ]
    write_rtstruct(s, odd, os.path.join(folder, "odd.dcm"))


if __name__ == "__main__":
    axial()
    coronal()
    dose()
    seeds()
    for name in ("axial", "coronal"):
        rs = pydicom.dcmread(os.path.join(HERE, name, "rs.dcm"))
        assert rs.Modality == "RTSTRUCT"
