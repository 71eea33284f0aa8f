#!/usr/bin/env python3
"""The peer pipeline surfcast's batch throughput is compared with: what
mesh-based QC tools do per scan, in one process per scan.

For each label of a label map: scikit-image marching cubes on its mask,
10 iterations of Laplacian smoothing (vtkSmoothPolyDataFilter), normals,
then one VTK 9 offscreen render (EGL) of all the meshes to a PNG, seen from
the front (anterior, head up), as `surfcast render --view anterior` does.

    python mc_vtk_preview.py INPUT.nii.gz OUT.png [--size 512]

Not a test; see README.md beside it for how the benchmark runs it.
"""
import argparse
import colorsys
import sys
import time

import nibabel as nib
import numpy as np
from skimage.measure import marching_cubes
import vtk
from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray


def label_mesh(mask, affine):
    """Marching cubes on one label's mask (cropped to its box, padded so the
    surface closes), in world (RAS) mm."""
    idx = np.argwhere(mask)
    lo = np.maximum(idx.min(0) - 1, 0)
    hi = idx.max(0) + 2
    sub = np.pad(mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]].astype(np.uint8), 1)
    verts, faces, _, _ = marching_cubes(sub, 0.5)
    verts = verts + lo - 1
    world = verts @ affine[:3, :3].T + affine[:3, 3]
    points = vtk.vtkPoints()
    points.SetData(numpy_to_vtk(np.ascontiguousarray(world, dtype=np.float32), deep=True))
    cells = np.hstack([np.full((len(faces), 1), 3), faces]).astype(np.int64).ravel()
    polys = vtk.vtkCellArray()
    polys.ImportLegacyFormat(numpy_to_vtkIdTypeArray(cells, deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    poly.SetPolys(polys)
    return poly


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--size", type=int, default=512)
    args = ap.parse_args()
    t0 = time.perf_counter()
    img = nib.load(args.input)
    data = np.asanyarray(img.dataobj).astype(np.int32)
    affine = img.affine
    labels = [l for l in np.unique(data) if l != 0]
    renderer = vtk.vtkRenderer()
    renderer.SetBackground(0, 0, 0)
    for i, l in enumerate(labels):
        poly = label_mesh(data == l, affine)
        smooth = vtk.vtkSmoothPolyDataFilter()
        smooth.SetInputData(poly)
        smooth.SetNumberOfIterations(10)
        normals = vtk.vtkPolyDataNormals()
        normals.SetInputConnection(smooth.GetOutputPort())
        normals.SetFeatureAngle(60)
        mapper = vtk.vtkPolyDataMapper()
        mapper.SetInputConnection(normals.GetOutputPort())
        mapper.ScalarVisibilityOff()
        actor = vtk.vtkActor()
        actor.SetMapper(mapper)
        r, g, b = colorsys.hsv_to_rgb((i * 0.618) % 1.0, 0.6, 1.0) if len(labels) > 1 else (1, 1, 1)
        actor.GetProperty().SetColor(r, g, b)
        renderer.AddActor(actor)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.AddRenderer(renderer)
    window.SetSize(args.size, args.size)
    # Front view: from anterior (+y in RAS) towards the centre, head up.
    renderer.ResetCamera()
    cam = renderer.GetActiveCamera()
    fx, fy, fz = cam.GetFocalPoint()
    cam.SetPosition(fx, fy + 1000.0, fz)
    cam.SetViewUp(0, 0, 1)
    cam.ParallelProjectionOn()
    renderer.ResetCamera()
    window.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.Update()
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(args.output)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()
    print(f"{args.input}: {len(labels)} labels, {time.perf_counter() - t0:.2f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
