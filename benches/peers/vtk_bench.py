#!/usr/bin/env python3
"""VTK peer of `surfcast bench`: the frame time of a ray-cast surface render.

Reads a label volume (IFT `.scn`, or NIfTI through nibabel), brought into
LPS+ voxel order as surfcast reads it, and renders every label as an opaque
shaded surface with vtkFixedPointVolumeRayCastMapper (VTK's CPU ray caster,
multithreaded): nearest interpolation, a step opacity (labels > 0 opaque),
a colour per label, ka 0.1, kd 0.7, ks 0.2, specular power 5, orthographic
camera, 512 x 512. It times `--frames` views of a full turn about the
vertical axis from the front view (as `surfcast bench` at tilt 90) after a
warm-up render, and prints one JSON line on stdout:

  {"peer":"vtk","volume":...,"frame_ms_median":...,"vtk_version":...,"threads":...}

`--save FILE.png` writes the first (front) view. Offscreen through EGL:
VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow is set unless already set.
Not part of any test; see benches/peers/README.md.
"""

import argparse
import colorsys
import json
import os
import statistics
import sys
import time

import numpy as np

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import vtk  # noqa: E402  (after the environment variable)
from vtk.util import numpy_support  # noqa: E402


def read_scn(path):
    """An IFT .scn volume: four text lines (SCN, nx ny nz, dx dy dz, bits),
    then raw little-endian voxels (8 = uint8, 16 = uint16, 32 = int32), x
    fastest, LPS+. Returns the (nz, ny, nx) array and the (dx, dy, dz)
    spacing."""
    with open(path, "rb") as f:
        lines = [f.readline().decode("ascii").strip() for _ in range(4)]
        if lines[0] != "SCN":
            sys.exit(f"{path}: not an SCN file")
        nx, ny, nz = (int(v) for v in lines[1].split())
        spacing = tuple(float(v) for v in lines[2].split())
        dtype = {"8": "<u1", "16": "<u2", "32": "<i4"}.get(lines[3])
        if dtype is None:
            sys.exit(f"{path}: unsupported bits {lines[3]}")
        data = np.frombuffer(f.read(nx * ny * nz * np.dtype(dtype).itemsize), dtype=dtype)
    return data.reshape(nz, ny, nx), spacing


def read_nifti(path):
    """A NIfTI volume through nibabel, in LPS+ voxel order as surfcast reads
    it: the closest canonical (RAS+) axes, then x and y flipped."""
    import nibabel as nib

    img = nib.as_closest_canonical(nib.load(path))
    data = np.asanyarray(img.dataobj)
    if data.ndim > 3:
        data = data[..., 0]
    data = np.rint(data).astype(np.int64)[::-1, ::-1, :]
    spacing = tuple(float(v) for v in img.header.get_zooms()[:3])
    return np.ascontiguousarray(data.transpose(2, 1, 0)), spacing


def label_colors(labels):
    """A distinct colour per label: hues a golden angle apart."""
    out = {}
    for i, label in enumerate(labels):
        h = (i * 0.618033988749895) % 1.0
        out[label] = colorsys.hsv_to_rgb(h, 0.55, 0.95)
    if len(labels) == 1:
        out[labels[0]] = (1.0, 1.0, 1.0)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("volume", help="label volume (.scn, .nii, .nii.gz)")
    ap.add_argument("--size", type=int, default=512, help="image side (512)")
    ap.add_argument("--frames", type=int, default=20, help="views of the full turn (20)")
    ap.add_argument(
        "--sample-distance",
        type=float,
        default=0.5,
        help="ray sample distance in units of the smallest voxel side (0.5)",
    )
    ap.add_argument("--threads", type=int, default=0, help="mapper threads (0: VTK's default, all cores)")
    ap.add_argument("--save", metavar="PNG", help="write the front view to this PNG")
    args = ap.parse_args()

    path = args.volume
    if path.endswith(".scn"):
        data, spacing = read_scn(path)
    else:
        data, spacing = read_nifti(path)
    nz, ny, nx = data.shape
    labels = sorted(int(v) for v in np.unique(data) if v > 0)
    if not labels:
        sys.exit(f"{path}: no labels > 0")
    # The fixed-point mapper takes up to 16-bit scalars.
    data = data.astype(np.uint8 if labels[-1] <= 255 else np.uint16)

    image = vtk.vtkImageData()
    image.SetDimensions(nx, ny, nz)
    image.SetSpacing(*spacing)
    image.SetOrigin(0.0, 0.0, 0.0)
    scalars = numpy_support.numpy_to_vtk(data.ravel(order="C"), deep=True)
    image.GetPointData().SetScalars(scalars)

    # Opacity: a step, labels > 0 opaque (with nearest interpolation the
    # samples are whole labels).
    opacity = vtk.vtkPiecewiseFunction()
    opacity.AddPoint(0.0, 0.0)
    opacity.AddPoint(0.5, 0.0)
    opacity.AddPoint(0.5001, 1.0)
    opacity.AddPoint(float(labels[-1]), 1.0)
    color = vtk.vtkColorTransferFunction()
    color.AddRGBPoint(0.0, 0.0, 0.0, 0.0)
    for label, (r, g, b) in label_colors(labels).items():
        color.AddRGBPoint(float(label), r, g, b)

    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetInterpolationTypeToNearest()
    prop.ShadeOn()
    prop.SetAmbient(0.1)
    prop.SetDiffuse(0.7)
    prop.SetSpecular(0.2)
    prop.SetSpecularPower(5.0)

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    # A fixed sampling (no interactive level of detail): one ray a pixel,
    # samples `--sample-distance` of the smallest voxel side apart.
    mapper.AutoAdjustSampleDistancesOff()
    mapper.SetImageSampleDistance(1.0)
    mapper.SetSampleDistance(args.sample_distance * min(spacing))
    if args.threads > 0:
        mapper.SetNumberOfThreads(args.threads)

    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    renderer = vtk.vtkRenderer()
    renderer.AddVolume(volume)
    renderer.SetBackground(0.0, 0.0, 0.0)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(args.size, args.size)
    window.AddRenderer(renderer)

    # The front view of an LPS+ volume: from anterior (-y) looking towards
    # +y, superior (+z) up; orthographic, the box diagonal across the image
    # as surfcast frames it.
    extent = np.array([nx, ny, nz], dtype=float) * np.array(spacing)
    center = extent / 2.0
    diagonal = float(np.linalg.norm(extent))
    camera = renderer.GetActiveCamera()
    camera.ParallelProjectionOn()
    camera.SetFocalPoint(*center)
    camera.SetPosition(center[0], center[1] - 2.0 * diagonal, center[2])
    camera.SetViewUp(0.0, 0.0, 1.0)
    camera.SetParallelScale(diagonal / 2.0)
    renderer.ResetCameraClippingRange(
        0.0, extent[0], 0.0, extent[1], 0.0, extent[2]
    )

    # Warm-up: the first render builds the mapper's tables and gradients.
    window.Render()
    if args.save:
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.ReadFrontBufferOff()
        grab.Update()
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(args.save)
        writer.SetInputConnection(grab.GetOutputPort())
        writer.Write()

    ms = []
    step = 360.0 / max(args.frames, 1)
    for i in range(args.frames):
        start = time.perf_counter()
        window.Render()
        ms.append((time.perf_counter() - start) * 1e3)
        # The next view: a turn about the vertical axis (the view up).
        camera.Azimuth(step)
        renderer.ResetCameraClippingRange(0.0, extent[0], 0.0, extent[1], 0.0, extent[2])

    out = {
        "peer": "vtk",
        "volume": os.path.basename(path),
        "dims": [nx, ny, nz],
        "labels": len(labels),
        "size": args.size,
        "frames": args.frames,
        "frame_ms_median": round(statistics.median(ms), 3),
        "frame_ms_min": round(min(ms), 3),
        "frame_ms_max": round(max(ms), 3),
        "mapper": "vtkFixedPointVolumeRayCastMapper",
        "sample_distance_mm": round(args.sample_distance * min(spacing), 4),
        "vtk_version": vtk.vtkVersion.GetVTKVersion(),
        "threads": mapper.GetNumberOfThreads(),
        "render_window": window.GetClassName(),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
