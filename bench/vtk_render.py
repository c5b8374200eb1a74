#!/usr/bin/env python3
"""VTK's volume ray casters on the scene `svi render` draws, for
bench/render-bench.sh (not a test). Run under xvfb-run (VTK's render window
needs a display, also for the CPU mapper):

    vtk_render.py RAW DIMS TYPE SPACING ORIGIN TF.json CAMERA SIZE MAPPER SHADE REPEAT OUT.png [SVI.png]

RAW: the store's level 0 (`svi export STORE RAW.raw`), x fastest; DIMS
X,Y,Z; TYPE u8|u16|i16|f32; SPACING and ORIGIN X,Y,Z (axes the identity);
TF.json: the transfer function in data values (svi's JSON, as
`svi_store_to_fog --tf-json` writes it); CAMERA: svi's --stats camera
string; MAPPER: fixed (vtkFixedPointVolumeRayCastMapper, CPU) or gpu
(vtkGPUVolumeRayCastMapper, OpenGL: Mesa's llvmpipe without a GPU); SHADE
0 or 1 (svi's Blinn-Phong material 0.25, 0.75, 0.35, 32 and its headlight).

The optical model is svi's: opacity per delta_ref of path (VTK's scalar
opacity unit distance = the smallest spacing), colour composited front to
back, sample distance 0.5 delta_ref, no automatic coarsening, full image
resolution. Prints "seconds S" (the fastest of REPEAT renders after a first
one that carries one-off costs; each render ends with WaitForCompletion) and,
with SVI.png, "relative_rmse E": the RGB distance of the two images over
black, both decoded from sRGB 8 bit to linear (svi's PNG is sRGB; VTK's
frame buffer holds its linear values, written as they are, so they are
encoded first).
"""
import json
import sys
import time

import vtk


def triple(text):
    return [float(v) for v in text.split(",")]


def camfield(cam, key):
    for part in cam.split():
        if part.startswith(key + "="):
            return part[len(key) + 1:]
    raise SystemExit("vtk_render.py: no %s in camera '%s'" % (key, cam))


def srgb_to_linear(c):
    c /= 255.0
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def linear_to_srgb8(c):
    c = min(max(c, 0.0), 1.0)
    s = 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055
    return int(round(s * 255))


def main():
    (raw, dims, vtype, spacing, origin, tfpath, cam, size, mapper_kind, shade, repeat, out) = sys.argv[1:13]
    svi_png = sys.argv[13] if len(sys.argv) > 13 else None
    dims = [int(v) for v in dims.split(",")]
    spacing, origin = triple(spacing), triple(origin)
    n = int(size)

    importer = vtk.vtkImageImport()
    data = open(raw, "rb").read()
    importer.CopyImportVoidPointer(data, len(data))
    {"u8": importer.SetDataScalarTypeToUnsignedChar, "u16": importer.SetDataScalarTypeToUnsignedShort,
     "i16": importer.SetDataScalarTypeToShort, "f32": importer.SetDataScalarTypeToFloat}[vtype]()
    importer.SetNumberOfScalarComponents(1)
    importer.SetWholeExtent(0, dims[0] - 1, 0, dims[1] - 1, 0, dims[2] - 1)
    importer.SetDataExtentToWholeExtent()
    importer.SetDataSpacing(*spacing)
    importer.SetDataOrigin(*origin)

    points = json.load(open(tfpath))["points"]
    opacity, colour = vtk.vtkPiecewiseFunction(), vtk.vtkColorTransferFunction()
    for p in points:
        opacity.AddPoint(p["value"], p["rgba"][3])
        colour.AddRGBPoint(p["value"], *p["rgba"][:3])
    prop = vtk.vtkVolumeProperty()
    prop.SetScalarOpacity(opacity)
    prop.SetColor(colour)
    prop.SetInterpolationTypeToLinear()
    prop.SetScalarOpacityUnitDistance(min(spacing))
    if shade == "1":
        prop.ShadeOn()
        prop.SetAmbient(0.25)
        prop.SetDiffuse(0.75)
        prop.SetSpecular(0.35)
        prop.SetSpecularPower(32)
    else:
        prop.ShadeOff()

    if mapper_kind == "fixed":
        mapper = vtk.vtkFixedPointVolumeRayCastMapper()
        mapper.SetImageSampleDistance(1.0)
        mapper.SetNumberOfThreads(2)
    else:
        mapper = vtk.vtkGPUVolumeRayCastMapper()
    mapper.SetInputConnection(importer.GetOutputPort())
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(0.5 * min(spacing))
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    ren = vtk.vtkRenderer()
    ren.SetBackground(0, 0, 0)
    ren.AddVolume(volume)
    camera = ren.GetActiveCamera()
    camera.SetPosition(*triple(camfield(cam, "eye")))
    camera.SetFocalPoint(*triple(camfield(cam, "target")))
    camera.SetViewUp(*triple(camfield(cam, "up")))
    camera.SetViewAngle(float(camfield(cam, "fov")))
    ren.ResetCameraClippingRange()
    ren.LightFollowCameraOn()  # the default light: a headlight, as svi's phong
    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(n, n)
    win.AddRenderer(ren)

    best = None
    for i in range(int(repeat) + 1):
        camera.Modified()  # every render casts its rays again
        t0 = time.perf_counter()
        win.Render()
        win.WaitForCompletion()
        t = time.perf_counter() - t0
        if i > 0:
            best = t if best is None else min(best, t)
    print("seconds %.4f" % best)

    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.Update()
    img = grab.GetOutput()
    # VTK's linear values, encoded as svi encodes its PNG.
    scalars = img.GetPointData().GetScalars()
    encoded = vtk.vtkImageData()
    encoded.DeepCopy(img)
    enc = encoded.GetPointData().GetScalars()
    lut = [linear_to_srgb8(v / 255.0) for v in range(256)]
    for i in range(scalars.GetNumberOfTuples() * 3):
        enc.SetValue(i, lut[int(scalars.GetValue(i))])
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(out)
    writer.SetInputData(encoded)
    writer.Write()

    if svi_png:
        reader = vtk.vtkPNGReader()
        reader.SetFileName(svi_png)
        reader.Update()
        s = reader.GetOutput().GetPointData().GetScalars()
        comps = s.GetNumberOfComponents()
        lin = [srgb_to_linear(float(v)) for v in range(256)]
        num = den = 0.0
        # Both images have row 0 at the bottom as VTK reads and grabs them.
        for p in range(s.GetNumberOfTuples()):
            for c in range(3):
                a = lin[int(s.GetValue(p * comps + c))]
                b = scalars.GetValue(p * 3 + c) / 255.0
                num += (a - b) ** 2
                den += a * a
        print("relative_rmse %.4f" % ((num / den) ** 0.5 if den > 0 else 0.0))


if __name__ == "__main__":
    main()
