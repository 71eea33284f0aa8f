"""Writes the multi-frame DICOM files that tests/dicom.rs reads: the 7-slice
CTs of ../dicom-compressed (raw_16: 16-bit signed, intercept -1024; raw_8:
8-bit) as Legacy Converted Enhanced CT Images, one file each, by highdicom.

    pip install pydicom==3.0.2 highdicom==0.28.2 numpy
    python tests/data/dicom-enhanced/make.py

highdicom puts each frame's place in its per-frame functional groups and
the rescale in the shared ones (Pixel Value Transformation); the frames are
written in reverse order of the slices, so a reader must place them by
their positions. Not part of the test command: the files are committed.
"""
import glob
import os

import highdicom as hd
import numpy as np
import pydicom
from pydicom.uid import generate_uid

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    for bits in (16, 8):
        folder = os.path.join(HERE, "..", "dicom-compressed", f"raw_{bits}")
        ct = [pydicom.dcmread(f) for f in sorted(glob.glob(os.path.join(folder, "*.dcm")))]
        ct.sort(key=lambda d: -float(d.ImagePositionPatient[2]))
        for n, d in enumerate(ct):
            # What highdicom needs of a source image and the test CT leaves out.
            d.StudyInstanceUID = generate_uid(entropy_srcs=["surfcast study"])
            d.FrameOfReferenceUID = generate_uid(entropy_srcs=["surfcast frame"])
            d.PatientID, d.PatientName, d.PatientBirthDate, d.PatientSex = "0", "Test^Phantom", "", "O"
            d.StudyID, d.StudyDate, d.StudyTime, d.AccessionNumber = "1", "20261224", "120000", ""
            d.ReferringPhysicianName, d.SeriesNumber, d.InstanceNumber = "", 1, n + 1
            d.SliceThickness = 2.5
            d.KVP, d.AcquisitionNumber, d.ImageType = 120, 1, ["ORIGINAL", "PRIMARY", "AXIAL"]
        enhanced = hd.legacy.LegacyConvertedEnhancedCTImage(
            legacy_datasets=ct,
            series_instance_uid=generate_uid(entropy_srcs=["surfcast enhanced", str(bits)]),
            series_number=2,
            sop_instance_uid=generate_uid(entropy_srcs=["surfcast enhanced sop", str(bits)]),
            instance_number=1,
        )
        path = os.path.join(HERE, f"enhanced_{bits}.dcm")
        enhanced.save_as(path)
        back = pydicom.dcmread(path)
        assert back.NumberOfFrames == 7
        frames = back.pixel_array
        for f, d in enumerate(ct):
            assert np.array_equal(frames[f], d.pixel_array), (bits, f)


main()
