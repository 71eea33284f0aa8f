"""Writes the compressed DICOM series that tests/dicom.rs reads, with their
uncompressed twins: 7 axial slices of 12 x 10 pixels each.

    pip install pydicom==3.0.2 numpy python-gdcm==3.2.6 pylibjpeg pylibjpeg-libjpeg
    python tests/data/dicom-compressed/make.py

GDCM makes the JPEG lossless and JPEG 2000 files (j2k: the lossless-only
syntax 1.2.840.10008.1.2.4.90; j2k_91: 1.2.840.10008.1.2.4.91, which GDCM
codes reversibly too), pydicom the RLE ones; each file is decoded again
(pylibjpeg, GDCM and pydicom) and checked against the formula.

j2k_lossy_16 is JPEG 2000 truly lossy (the irreversible 9/7 wavelet at a
rate of 5, in 8 x 8 tiles), and j2k_lossy_16_openjpeg the same slices as
OpenJPEG (in GDCM) decodes them, uncompressed: a decoder should agree with
it within rounding.
Not part of the test command: the files are committed.
"""
import os
import shutil

import gdcm
import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, RLELossless, generate_uid

HERE = os.path.dirname(os.path.abspath(__file__))
COLUMNS, ROWS, SLICES = 12, 10, 7


def values(bits):
    """Slice k's pixels, row by row: the formula tests/dicom.rs checks."""
    j, i = np.mgrid[0:ROWS, 0:COLUMNS]
    out = []
    for k in range(SLICES):
        if bits == 16:
            out.append((i * 3 + j * 50 + k * 700 - 900).astype(np.int16))
        else:
            out.append(((i * 7 + j * 19 + k * 31) % 256).astype(np.uint8))
    return out


def write_raw(folder, bits, series):
    os.makedirs(folder, exist_ok=True)
    for k, pixels in enumerate(values(bits)):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=[series, str(k)])
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.Modality = "CT"
        ds.SeriesInstanceUID = series
        ds.ImagePositionPatient = [-5.0, -7.0, 10.0 + 2.5 * k]
        ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        ds.PixelSpacing = [0.9, 0.7]
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.Rows, ds.Columns = ROWS, COLUMNS
        ds.BitsAllocated = bits
        ds.BitsStored = bits
        ds.HighBit = bits - 1
        ds.PixelRepresentation = 1 if bits == 16 else 0
        ds.RescaleSlope = 1
        ds.RescaleIntercept = -1024 if bits == 16 else 0
        ds.PixelData = pixels.tobytes()
        ds.save_as(os.path.join(folder, f"slice{k}.dcm"), enforce_file_format=True)


def gdcm_transcode(src, dst, syntax, codec=None):
    os.makedirs(dst, exist_ok=True)
    for name in sorted(os.listdir(src)):
        reader = gdcm.ImageReader()
        reader.SetFileName(os.path.join(src, name))
        assert reader.Read(), name
        change = gdcm.ImageChangeTransferSyntax()
        change.SetTransferSyntax(gdcm.TransferSyntax(syntax))
        if codec is not None:
            change.SetUserCodec(codec)
        change.SetInput(reader.GetImage())
        assert change.Change(), name
        writer = gdcm.ImageWriter()
        writer.SetFileName(os.path.join(dst, name))
        writer.SetFile(reader.GetFile())
        writer.SetImage(change.GetOutput())
        assert writer.Write(), name


def j2k_lossy(src, dst, decoded):
    codec = gdcm.JPEG2000Codec()
    codec.SetReversible(False)
    codec.SetRate(0, 5.0)
    codec.SetTileSize(8, 8)
    codec.SetNumberOfResolutions(2)
    gdcm_transcode(src, dst, gdcm.TransferSyntax.JPEG2000, codec)
    gdcm_transcode(dst, decoded, gdcm.TransferSyntax.ExplicitVRLittleEndian)


def rle(src, dst):
    os.makedirs(dst, exist_ok=True)
    for name in sorted(os.listdir(src)):
        ds = pydicom.dcmread(os.path.join(src, name))
        ds.compress(RLELossless, encoding_plugin="pydicom")
        ds.save_as(os.path.join(dst, name))


def check(folder, bits, syntax):
    expected = values(bits)
    for k in range(SLICES):
        ds = pydicom.dcmread(os.path.join(folder, f"slice{k}.dcm"))
        assert ds.file_meta.TransferSyntaxUID == syntax, (folder, ds.file_meta.TransferSyntaxUID)
        assert np.array_equal(ds.pixel_array, expected[k]), folder


def main():
    for bits in (16, 8):
        raw = os.path.join(HERE, f"raw_{bits}")
        shutil.rmtree(raw, ignore_errors=True)
        write_raw(raw, bits, generate_uid(entropy_srcs=["surfcast", str(bits)]))
        for name, syntax in (
            ("jpeg_sv1", gdcm.TransferSyntax.JPEGLosslessProcess14_1),
            ("jpeg_p14", gdcm.TransferSyntax.JPEGLosslessProcess14),
            ("j2k", gdcm.TransferSyntax.JPEG2000Lossless),
            ("j2k_91", gdcm.TransferSyntax.JPEG2000),
        ):
            out = os.path.join(HERE, f"{name}_{bits}")
            shutil.rmtree(out, ignore_errors=True)
            gdcm_transcode(raw, out, syntax)
            check(out, bits, str(gdcm.TransferSyntax(syntax).GetString()).strip("\0 "))
        if bits == 16:
            lossy, decoded = os.path.join(HERE, "j2k_lossy_16"), os.path.join(HERE, "j2k_lossy_16_openjpeg")
            shutil.rmtree(lossy, ignore_errors=True)
            shutil.rmtree(decoded, ignore_errors=True)
            j2k_lossy(raw, lossy, decoded)
            lossy_pixels = [pydicom.dcmread(os.path.join(lossy, f"slice{k}.dcm")).pixel_array for k in range(SLICES)]
            for k in range(SLICES):
                d = pydicom.dcmread(os.path.join(decoded, f"slice{k}.dcm"))
                assert d.file_meta.TransferSyntaxUID == ExplicitVRLittleEndian
                assert np.abs(d.pixel_array.astype(int) - lossy_pixels[k]).max() <= 1
            error = np.mean([np.abs(p.astype(int) - e).mean() for p, e in zip(lossy_pixels, values(16))])
            assert error > 0.5, f"j2k_lossy_16 is lossy (mean error {error})"
        out = os.path.join(HERE, f"rle_{bits}")
        shutil.rmtree(out, ignore_errors=True)
        rle(raw, out)
        check(out, bits, RLELossless)
        check(raw, bits, ExplicitVRLittleEndian)


main()
