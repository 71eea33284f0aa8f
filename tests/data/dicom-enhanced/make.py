"""Writes the multi-frame DICOM files that tests/dicom.rs reads: the 7-slice
CTs of ../dicom-compressed (raw_16: 16-bit signed, intercept -1024; raw_8:
8-bit) as Legacy Converted Enhanced CT Images, one file each, by highdicom,
then compressed:

- raw_B/mf.dcm: uncompressed (B bits);
- jpeg_B/mf.dcm: JPEG lossless (selection value 1) by GDCM, a fragment a
  frame and an empty offset table;
- rle_B/mf.dcm: RLE lossless by pydicom, with an offset table;
- j2k_B/mf.dcm: JPEG 2000 lossless by GDCM, a fragment a frame;
- jpeg_split_16/mf.dcm, jpeg_bot_16/mf.dcm: jpeg_16's frames in two
  fragments each (pydicom's encapsulate), without and with an offset table.

Each in a folder of its own: the copies share their series' UID, and a
reader given one file looks for the rest of its series beside it.

    pip install pydicom==3.0.2 highdicom==0.28.2 python-gdcm==3.2.6 numpy
    python tests/data/dicom-enhanced/make.py

highdicom puts each frame's place in its per-frame functional groups and
the rescale in the shared ones (Pixel Value Transformation); the frames are
written in reverse order of the slices, so a reader must place them by
their positions. Each file is decoded again by pydicom and checked against
the slices. Not part of the test command: the files are committed.
"""
import glob
import os

import gdcm
import highdicom as hd
import numpy as np
import pydicom
from pydicom.encaps import encapsulate, generate_frames
from pydicom.uid import RLELossless, generate_uid

HERE = os.path.dirname(os.path.abspath(__file__))


def gdcm_transcode(src, dst, syntax):
    r = gdcm.ImageReader()
    r.SetFileName(src)
    assert r.Read()
    change = gdcm.ImageChangeTransferSyntax()
    change.SetTransferSyntax(gdcm.TransferSyntax(syntax))
    change.SetInput(r.GetImage())
    assert change.Change()
    w = gdcm.ImageWriter()
    w.SetFileName(dst)
    w.SetFile(r.GetFile())
    w.SetImage(change.GetOutput())
    assert w.Write()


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
        out = lambda name: os.makedirs(os.path.join(HERE, name), exist_ok=True) or os.path.join(HERE, name, "mf.dcm")
        path = out(f"raw_{bits}")
        enhanced.save_as(path)
        back = pydicom.dcmread(path)
        assert back.NumberOfFrames == 7
        frames = back.pixel_array
        for f, d in enumerate(ct):
            assert np.array_equal(frames[f], d.pixel_array), (bits, f)
        jpeg = out(f"jpeg_{bits}")
        gdcm_transcode(path, jpeg, gdcm.TransferSyntax.JPEGLosslessProcess14_1)
        j2k = out(f"j2k_{bits}")
        gdcm_transcode(path, j2k, gdcm.TransferSyntax.JPEG2000Lossless)
        rle = pydicom.dcmread(path)
        rle.compress(RLELossless, encoding_plugin="pydicom")
        rle.save_as(out(f"rle_{bits}"))
        written = [jpeg, j2k, out(f"rle_{bits}")]
        if bits == 16:
            for name, bot in (("jpeg_split_16", False), ("jpeg_bot_16", True)):
                d = pydicom.dcmread(jpeg)
                jframes = list(generate_frames(d.PixelData, number_of_frames=7))
                d.PixelData = encapsulate(jframes, fragments_per_frame=2, has_bot=bot)
                d.save_as(out(name))
                written.append(out(name))
        for p in written:
            back = pydicom.dcmread(p)
            assert np.array_equal(back.pixel_array, frames), p


main()
