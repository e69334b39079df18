# pvbatch script: sort-last (IceT) render benchmark for one mesh / size / rank count.
#
# Usage (see run.sh):
#   DISPLAY=:N mpiexec -np R ... pvbatch --force-offscreen-rendering --disable-xdisplay-test \
#       pv_render.py MESH.ply WIDTH HEIGHT FRAMES OUT.json [SCREENSHOT.png]
#
# Rank 0 runs this script (pvbatch is not in --symmetric mode); the other ranks are ParaView
# render servers. The PLY reader is serial, so it produces the whole mesh on rank 0 and empty
# output elsewhere; RedistributeDataSet then splits the cells over all ranks. Each rank renders
# its part with Mesa (llvmpipe) and IceT composites the images (sort-last).
#
# Timed: wall time of Render() on rank 0 per frame (includes the local draw, the IceT composite
# and the wait for the slowest rank). After every timed frame the IceT state of the current
# context on rank 0 is read with ctypes (ICET_COMPOSITE_TIME, ICET_RENDER_TIME, ...), if the
# IceT library can be found in the process.
import ctypes
import ctypes.util
import datetime
import json
import math
import os
import statistics
import sys
import time

from paraview.simple import *  # noqa: F401,F403
import paraview.simple as pvs
from paraview import servermanager

pvs._DisableFirstRenderCameraReset()

WARMUP = 3
AZIMUTH_DEG = 3.6
FOV_DEG = 40.0
DIST_RADII = 2.5


def icet_probe():
    """Return a function giving a dict of IceT timing state (seconds), or None."""
    lib = None
    # Prefer a library that is already loaded into this process (ParaView's vendored IceT).
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({l.split()[-1] for l in f if "icet" in l.lower() and l.split()[-1].startswith("/")})
    except OSError:
        paths = []
    for p in paths:
        if "Core" in os.path.basename(p) or "icet" in os.path.basename(p).lower():
            try:
                cand = ctypes.CDLL(p)
                cand.icetGetDoublev
                cand.icetGetContext
                lib = cand
                break
            except (OSError, AttributeError):
                continue
    if lib is None:
        return None, paths
    lib.icetGetContext.restype = ctypes.c_void_p
    lib.icetGetDoublev.argtypes = [ctypes.c_uint32, ctypes.POINTER(ctypes.c_double)]
    lib.icetGetIntegerv.argtypes = [ctypes.c_uint32, ctypes.POINTER(ctypes.c_int)]
    # IceT 2.1/2.2 state enums (IceT.h): ICET_STATE_TIMING_START = 0xC0.
    enums = {
        "render": 0xC1, "buffer_read": 0xC2, "buffer_write": 0xC3, "compress": 0xC4,
        "interlace": 0xC5, "blend": 0xC6, "composite": 0xC7, "collect": 0xC8,
        "total_draw": 0xC9,
    }
    ICET_NUM_PROCESSES = 0x0003  # ICET_STATE_ENGINE_START | 0x0003

    def read():
        if not lib.icetGetContext():
            return None
        out = {}
        for k, e in enums.items():
            v = ctypes.c_double(-1.0)
            lib.icetGetDoublev(e, ctypes.byref(v))
            out[k] = v.value
        n = ctypes.c_int(-1)
        lib.icetGetIntegerv(ICET_NUM_PROCESSES, ctypes.byref(n))
        out["num_processes"] = n.value
        return out

    return read, paths


def main():
    if len(sys.argv) < 6:
        print("usage: pv_render.py MESH W H FRAMES OUT.json [SCREENSHOT.png]")
        sys.exit(2)
    mesh, width, height, frames, out_json = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    shot = sys.argv[6] if len(sys.argv) > 6 else ""

    pm = servermanager.vtkProcessModule.GetProcessModule()
    ranks = pm.GetNumberOfLocalPartitions()

    t0 = time.perf_counter()
    reader = PLYReader(FileNames=[mesh])
    red = RedistributeDataSet(Input=reader)
    red.UpdatePipeline()
    load_s = time.perf_counter() - t0
    info = red.GetDataInformation()
    ncells = info.GetNumberOfCells()
    npoints = info.GetNumberOfPoints()
    b = info.GetBounds()

    view = CreateView("RenderView")
    view.ViewSize = [width, height]
    view.OrientationAxesVisibility = 0
    view.UseFXAA = 0
    try:
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass
    view.Background = [0.1, 0.1, 0.1]
    SetActiveView(view)
    disp = Show(red, view)
    disp.SetRepresentationType("Surface")
    disp.ColorArrayName = ["POINTS", ""]
    disp.DiffuseColor = [0.8, 0.8, 0.8]
    disp.AmbientColor = [0.8, 0.8, 0.8]

    Render(view)  # first render (pipeline update, geometry delivery); camera is set after it

    # Camera: orbit about the bounding-box centre at 2.5 bounding radii with a 40 degree FOV.
    cx, cy, cz = (b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2
    r = 0.5 * math.sqrt((b[1] - b[0]) ** 2 + (b[3] - b[2]) ** 2 + (b[5] - b[4]) ** 2)
    view.CameraFocalPoint = [cx, cy, cz]
    view.CameraPosition = [cx, cy, cz + DIST_RADII * r]
    view.CameraViewUp = [0.0, 1.0, 0.0]
    view.CameraViewAngle = FOV_DEG
    view.CameraParallelProjection = 0
    cam = GetActiveCamera()
    Render(view)
    cam_check = [list(cam.GetPosition()), list(cam.GetFocalPoint()), cam.GetViewAngle()]

    for _ in range(WARMUP):
        Render(view)
        cam.Azimuth(AZIMUTH_DEG)

    probe, icet_libs = icet_probe()
    frame_ms, icet = [], []
    for _ in range(frames):
        t = time.perf_counter()
        Render(view)
        frame_ms.append((time.perf_counter() - t) * 1e3)
        if probe is not None:
            icet.append(probe())
        cam.Azimuth(AZIMUTH_DEG)

    comp_ms = None
    icet_med = None
    good = [s for s in icet if s is not None]
    if good:
        icet_med = {k: statistics.median([s[k] for s in good]) * (1e3 if k != "num_processes" else 1)
                    for k in good[0]}
        if ranks > 1 and len(good) == len(icet):
            comp_ms = icet_med["composite"]

    if shot:
        # Screenshot after timing (frame 0 camera restored) for a visual check across rank counts.
        view.CameraFocalPoint = [cx, cy, cz]
        view.CameraPosition = [cx, cy, cz + DIST_RADII * r]
        view.CameraViewUp = [0.0, 1.0, 0.0]
        Render(view)
        SaveScreenshot(shot, view, ImageResolution=[width, height])

    med = statistics.median(frame_ms)
    res = {
        "tool": "ParaView pvbatch + IceT (sort-last)",
        "paraview_version": servermanager.vtkSMProxyManager.GetParaViewSourceVersion(),
        "mesh": os.path.basename(mesh), "mesh_path": os.path.abspath(mesh),
        "cells": ncells, "points": npoints, "bounds": list(b),
        "width": width, "height": height, "ranks": ranks,
        "warmup_frames": WARMUP, "frames": frames, "azimuth_deg_per_frame": AZIMUTH_DEG,
        "fov_deg": FOV_DEG, "distance_bounding_radii": DIST_RADII, "fxaa": False,
        "load_redistribute_s": load_s,
        "camera_start": {"position": cam_check[0], "focal_point": cam_check[1], "view_angle": cam_check[2]},
        "render_ms": frame_ms, "median_ms": med,
        "min_ms": min(frame_ms), "max_ms": max(frame_ms),
        "composite_ms": comp_ms,
        "icet_median_ms": icet_med,
        "icet_libs_in_process": icet_libs,
        "timestamp": datetime.datetime.now().isoformat(timespec="seconds"),
    }
    with open(out_json, "w") as f:
        json.dump(res, f, indent=1)
    print("PVRESULT mesh=%s size=%dx%d ranks=%d cells=%d median_ms=%.1f composite_ms=%s"
          % (res["mesh"], width, height, ranks, ncells, med,
             "%.1f" % comp_ms if comp_ms is not None else "n/a"))
    sys.stdout.flush()


main()
