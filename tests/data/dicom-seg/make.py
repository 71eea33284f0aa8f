"""Writes the DICOM SEG files that tests/dicom_seg.rs reads, and their NIfTI
twin: segmentations of the 7-slice CT in ../dicom-compressed/raw_16 (12 x 10
pixels a slice), made by highdicom.

    pip install pydicom==3.0.2 highdicom==0.28.2 nibabel numpy
    python tests/data/dicom-seg/make.py

- binary.dcm: three segments, BINARY (a bit a pixel). "bone" and "skin"
  overlap in two voxels; slices 3 and 6 hold no segment, so highdicom
  leaves their frames out.
- fractional.dcm: the same as FRACTIONAL (probabilities), plus a voxel at
  probability 0.3 (outside: under half) and one at 0.6 (inside).
- labelmap.dcm: the expected label map as a LABELMAP segmentation (its own
  SOP class; pixels are segment numbers).
- expected.nii.gz: the label map a reader should make of binary.dcm (the
  lower segment number where segments overlap), over the slices the SEG
  spans (0 to 5), in the CT's place (its affine, RAS).

Not part of the test command: the files are committed.
"""
import glob
import os

import highdicom as hd
import nibabel as nib
import numpy as np
import pydicom
from pydicom.sr.codedict import codes
from pydicom.uid import generate_uid

HERE = os.path.dirname(os.path.abspath(__file__))
CT = os.path.join(HERE, "..", "dicom-compressed", "raw_16")
COLUMNS, ROWS, SLICES = 12, 10, 7
SEGMENTS = [
    ("bone", (241, 214, 145), codes.SCT.Bone),
    ("skin", (177, 122, 101), codes.SCT.Skin),
    ("lesion", (0, 151, 206), codes.SCT.Neoplasm),
]


def masks():
    """masks[k, j, i, s]: whether voxel (column i, row j, slice k) is in
    segment s + 1: the formula tests/dicom_seg.rs checks."""
    k, j, i = np.mgrid[0:SLICES, 0:ROWS, 0:COLUMNS]
    bone = np.isin(k, [0, 1, 2, 4, 5]) & ((i - 5) ** 2 + (j - 4) ** 2 <= 9)
    skin = np.isin(k, [1, 2]) & (i >= 8)
    lesion = (k == 5) & (j == 0) & (i < 3)
    return np.stack([bone, skin, lesion], axis=-1)


def labels(m):
    """The lower segment number where segments overlap."""
    out = np.zeros(m.shape[:3], np.uint8)
    for s in reversed(range(m.shape[-1])):
        out[m[..., s]] = s + 1
    return out


def descriptions():
    out = []
    for n, (name, rgb, prop) in enumerate(SEGMENTS, start=1):
        out.append(
            hd.seg.SegmentDescription(
                segment_number=n,
                segment_label=name,
                segmented_property_category=codes.SCT.Tissue,
                segmented_property_type=prop,
                algorithm_type=hd.seg.SegmentAlgorithmTypeValues.MANUAL,
                display_color=hd.color.CIELabColor.from_rgb(*rgb),
            )
        )
    return out


def write(name, array, kind, **extra):
    ct = sorted((pydicom.dcmread(f) for f in glob.glob(os.path.join(CT, "*.dcm"))),
                key=lambda d: float(d.ImagePositionPatient[2]))
    for d in ct:
        # What highdicom needs of a source image and the test CT leaves out.
        d.StudyInstanceUID = generate_uid(entropy_srcs=["surfcast study"])
        d.FrameOfReferenceUID = generate_uid(entropy_srcs=["surfcast frame"])
        d.PatientID, d.PatientName, d.PatientBirthDate, d.PatientSex = "0", "Test^Phantom", "", "O"
        d.StudyID, d.StudyDate, d.StudyTime, d.AccessionNumber = "1", "20261224", "120000", ""
        d.ReferringPhysicianName, d.SeriesNumber = "", 1
        d.SliceThickness = 2.5
    seg = hd.seg.Segmentation(
        source_images=ct,
        pixel_array=array,
        segmentation_type=kind,
        segment_descriptions=descriptions(),
        series_instance_uid=generate_uid(entropy_srcs=["surfcast seg", name]),
        series_number=100,
        sop_instance_uid=generate_uid(entropy_srcs=["surfcast seg sop", name]),
        instance_number=1,
        manufacturer="surfcast tests",
        manufacturer_model_name="make.py",
        software_versions="1",
        device_serial_number="1",
        series_description=f"test {name}",
        **extra,
    )
    path = os.path.join(HERE, name)
    seg.save_as(path)
    return path, ct


def main():
    m = masks()
    expected = labels(m)
    path, ct = write("binary.dcm", m.astype(np.uint8), hd.seg.SegmentationTypeValues.BINARY)
    back = pydicom.dcmread(path)
    # A frame for each slice where a segment is: bone 5, skin 2, lesion 1.
    assert back.NumberOfFrames == 8, back.NumberOfFrames
    frac = m.astype(np.float32)
    frac[5, 9, 11, 2] = 0.3
    frac[5, 9, 10, 2] = 0.6
    write("fractional.dcm", frac, hd.seg.SegmentationTypeValues.FRACTIONAL)
    write("labelmap.dcm", expected, hd.seg.SegmentationTypeValues.LABELMAP)
    # The NIfTI twin, over the slices the SEG spans (0 to 5): the CT's
    # affine (LPS to RAS), voxel (i, j, k) at position + i*row*dc + j*col*dr + k*dz.
    first = ct[0]
    px = [float(x) for x in first.ImagePositionPatient]
    dr, dc = (float(x) for x in first.PixelSpacing)
    dz = float(ct[1].ImagePositionPatient[2]) - float(ct[0].ImagePositionPatient[2])
    lps = np.array([[dc, 0, 0, px[0]], [0, dr, 0, px[1]], [0, 0, dz, px[2]], [0, 0, 0, 1]])
    ras = np.diag([-1, -1, 1, 1]) @ lps
    data = np.transpose(expected[:6], (2, 1, 0))  # (i, j, k)
    img = nib.Nifti1Image(data, ras)
    img.header.set_intent("label")
    img.header.set_xyzt_units("mm")
    nib.save(img, os.path.join(HERE, "expected.nii.gz"))


main()
