# pvbatch script (ParaView 5.11): the peer that bench/large_mesh/run.py --paraview sets beside
# ecove. Reads a PLY (rank 0), splits its cells over the ranks (RedistributeDataSet) when there
# are several, renders an orbit like ecove's (Azimuth 360 / FRAMES degrees a frame), and prints
#   loaded S          seconds since the script started, the reader and the split updated
#   first frame S     seconds since the script started, the first image rendered
#   frame MS          each later Render() in milliseconds
# on rank 0 (pvbatch runs the script there; the other ranks serve it).
#   mpiexec -np N pvbatch --force-offscreen-rendering --disable-xdisplay-test paraview_frames.py MESH FRAMES W H
import sys
import time

t0 = time.time()
from paraview.simple import (GetActiveCamera, GetActiveViewOrCreate, PLYReader, RedistributeDataSet, Render,  # noqa: E402
                             ResetCamera, Show)
from paraview import servermanager  # noqa: E402

mesh, frames, width, height = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
ranks = servermanager.vtkProcessModule.GetProcessModule().GetNumberOfLocalPartitions()
source = PLYReader(FileNames=[mesh])
if ranks > 1:
    source = RedistributeDataSet(Input=source)
source.UpdatePipeline()
print(f"ranks {ranks}", flush=True)
print(f"loaded {time.time() - t0:.3f}", flush=True)
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = [width, height]
view.UseFXAA = 0
view.OrientationAxesVisibility = 0
Show(source, view)
ResetCamera()
Render(view)
print(f"first frame {time.time() - t0:.3f}", flush=True)
camera = GetActiveCamera()
for _ in range(frames - 1):
    camera.Azimuth(360.0 / frames)
    t = time.time()
    Render(view)
    print(f"frame {1000 * (time.time() - t):.1f}", flush=True)
