#!/usr/bin/env python3
"""Issue 5, target 2: time VTK's CPU ray caster, vtkFixedPointVolumeRayCastMapper, on a raw volume.

    xvfb-run -a python3 bench/vtk_fixedpoint.py VOLUME.raw --dims X,Y,Z --type u8|u16|i16|f32
        --range LO,HI --tf TF.txt --eye X,Y,Z --lookat X,Y,Z --half-width W
        [--spacing SX,SY,SZ] [--origin X,Y,Z] [--unit D]
        [--res 512] [--step 1] [--threads N] [--frames 3] [--png OUT.png]

The scene is set up to match `vdb_compare render VOLUME --algo regular:step=S` as closely as VTK
allows: the mapper is created directly (not the smart mapper); parallel projection with the camera
vdb_compare resolved (eye, point looked at, up 0,1,0, parallel scale = half the image height); the
same transfer function points mapped through the same value range (colour by
vtkColorTransferFunction, opacity by vtkPiecewiseFunction, ScalarOpacityUnitDistance = --unit,
vdb_compare's opacity unit in world units, default 1); the voxels at --origin + (i, j, k) *
--spacing (default 0 and 1: voxel (i, j, k) at world (i, j, k)); linear interpolation; no
shading; fixed sample distance (SetSampleDistance(step), in world units,
AutoAdjustSampleDistancesOff, SetImageSampleDistance(1): one ray per pixel); thread count by vtkMultiThreader.SetGlobalMaximumNumberOfThreads and the mapper's own
SetNumberOfThreads.

Output, key=value lines: frame_seconds_<i> for every frame, frame_seconds_median and _min over
the frames after the first (the first frame builds VTK's internal tables), samples per ray are
not available from VTK.
"""
import argparse
import statistics
import sys
import time

import vtk


def floats(s, n):
    v = [float(x) for x in s.split(",")]
    if len(v) != n:
        raise SystemExit("expected %d comma-separated numbers, got '%s'" % (n, s))
    return v


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("volume")
    p.add_argument("--dims", required=True)
    p.add_argument("--type", default="u8", choices=["u8", "u16", "i16", "f32"])
    p.add_argument("--range", required=True, help="LO,HI: data values mapped to the TF's 0..1")
    p.add_argument("--tf", required=True, help="vdb_compare transfer function file (u r g b a)")
    p.add_argument("--eye", required=True)
    p.add_argument("--lookat", required=True)
    p.add_argument("--half-width", type=float, required=True)
    p.add_argument("--spacing", default="1,1,1")
    p.add_argument("--origin", default="0,0,0")
    p.add_argument("--unit", type=float, default=1.0, help="opacity unit distance (world)")
    p.add_argument("--res", type=int, default=512)
    p.add_argument("--step", type=float, default=1.0)
    p.add_argument("--threads", type=int, default=0, help="0: all")
    p.add_argument("--frames", type=int, default=3)
    p.add_argument("--png", default="")
    a = p.parse_args()

    nx, ny, nz = [int(x) for x in a.dims.split(",")]
    lo, hi = floats(a.range, 2)

    if a.threads > 0:
        vtk.vtkMultiThreader.SetGlobalMaximumNumberOfThreads(a.threads)

    reader = vtk.vtkImageReader2()
    reader.SetFileName(a.volume)
    {"u8": reader.SetDataScalarTypeToUnsignedChar,
     "u16": reader.SetDataScalarTypeToUnsignedShort,
     "i16": reader.SetDataScalarTypeToShort,
     "f32": reader.SetDataScalarTypeToFloat}[a.type]()
    reader.SetNumberOfScalarComponents(1)
    reader.SetFileDimensionality(3)
    reader.SetDataExtent(0, nx - 1, 0, ny - 1, 0, nz - 1)
    reader.SetDataSpacing(*floats(a.spacing, 3))
    reader.SetDataOrigin(*floats(a.origin, 3))  # voxel (i,j,k) where vdb_compare puts it
    reader.SetDataByteOrderToLittleEndian()
    reader.SetFileLowerLeft(True)  # x fastest, then y, then z, no row flip
    reader.Update()

    # Transfer function: the vdb_compare points, u in [0,1] -> data value lo + u (hi - lo)
    color = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    with open(a.tf) as f:
        for line in f:
            line = line.split("#")[0].split()
            if not line:
                continue
            u, r, g, b, al = [float(x) for x in line]
            x = lo + u * (hi - lo)
            color.AddRGBPoint(x, r, g, b)
            opacity.AddPoint(x, al)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(a.unit)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()  # directly, not vtkSmartVolumeMapper
    mapper.SetInputConnection(reader.GetOutputPort())
    mapper.AutoAdjustSampleDistancesOff()
    mapper.SetSampleDistance(a.step)
    mapper.SetImageSampleDistance(1.0)
    if hasattr(mapper, "LockSampleDistanceToInputSpacingOff"):
        mapper.LockSampleDistanceToInputSpacingOff()
    if a.threads > 0 and hasattr(mapper, "SetNumberOfThreads"):
        mapper.SetNumberOfThreads(a.threads)

    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    ren = vtk.vtkRenderer()
    ren.SetBackground(0, 0, 0)
    ren.AddVolume(volume)
    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(a.res, a.res)
    win.AddRenderer(ren)

    cam = ren.GetActiveCamera()
    cam.ParallelProjectionOn()
    cam.SetPosition(*floats(a.eye, 3))
    cam.SetFocalPoint(*floats(a.lookat, 3))
    cam.SetViewUp(0.0, 1.0, 0.0)
    cam.SetParallelScale(a.half_width)  # half the image height (square image)
    ren.ResetCameraClippingRange()

    times = []
    for i in range(max(2, a.frames)):
        cam.Modified()  # make sure every frame casts every ray again
        t = time.perf_counter()
        win.Render()
        times.append(time.perf_counter() - t)
        print("frame_seconds_%d=%.6f" % (i, times[-1]))
    later = times[1:]
    print("frame_seconds_median=%.6f" % statistics.median(later))
    print("frame_seconds_min=%.6f" % min(later))
    print("mapper_threads=%s" % (mapper.GetNumberOfThreads() if hasattr(mapper, "GetNumberOfThreads") else "?"))
    print("vtk_version=%s" % vtk.vtkVersion.GetVTKVersion())

    if a.png:
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(win)
        grab.ReadFrontBufferOff()
        grab.Update()
        w = vtk.vtkPNGWriter()
        w.SetFileName(a.png)
        w.SetInputConnection(grab.GetOutputPort())
        w.Write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
