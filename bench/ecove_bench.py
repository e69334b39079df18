"""What the Python benchmarks share: where meshes and the ecove binary are, and one core per node."""
import os
import shutil
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
ECOVE = os.path.join(ROOT, "build", "src", "app", "ecove")
# One core per node: llvmpipe with LP_NUM_THREADS=1 still rasterizes on a thread beside the
# caller's, so an unpinned run uses up to two cores (dragon, P = 2: 55 ms a node unpinned, 97 ms
# pinned, against 136-143 ms per frame for two real nodes sharing this machine's two cores).
PIN = ["taskset", "-c", "0"] if shutil.which("taskset") else []


def mesh_path(name, who):
    """The mesh `name` in ECOVE_MESH_DIR (default ../shared/meshes beside the checkout); exits naming it when missing.
    A generated model (gaea-sphere:N, torus-knot:N, pipe:N, plate:N, filleted-box:N) is its own name."""
    if name.split(":")[0] in ("gaea-sphere", "torus-knot", "pipe", "plate", "filleted-box") and ":" in name:
        return name
    folder = os.environ.get("ECOVE_MESH_DIR") or os.path.join(ROOT, "..", "shared", "meshes")
    path = os.path.join(folder, name)
    if not os.path.exists(path):
        sys.exit(f"{who}: {path}: no such mesh (set ECOVE_MESH_DIR)")
    return path
