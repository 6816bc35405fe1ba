"""Build ``models/geometry/``: display meshes shared by imported OpenSim models.

Run once from the repository root (needs ``vtk``; sources under ``$UNLOADER_SOURCES``,
default ``/work/shared/datasets``)::

    python models/make_geometry.py

Every ``.vtp`` of OpenSim's generic geometry (Gait2354/Gait2392 bodies, from
opensim-models) and of the Rajagopal family (both sides, from opensim-core) is converted
to binary STL, decimated for display to at most :data:`MAX_FACES` triangles, units
unchanged (metres, the body's frame). ``unloader import-osim`` and ``unloader run --model
X.osim`` look a mesh the .osim names up here (as ``<stem>.stl``) when the model's own
``Geometry/`` folder does not have it, so an imported model shows a whole body. Display
only: kinematics and inertias never come from meshes. Licences: ``models/LICENSES.md``.
"""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "models" / "geometry"
SOURCES = Path(os.environ.get("UNLOADER_SOURCES", "/work/shared/datasets"))
FOLDERS = (SOURCES / "opensim-models/Geometry", SOURCES / "opensim-core/Geometry")  # first wins
MAX_FACES = 1500  # triangles per display mesh


def build_geometry() -> list[Path]:
    """Convert every source .vtp to ``models/geometry/<stem>.stl``; the files written."""
    from pipeline.model.meshes import decimate, read_mesh

    OUT.mkdir(parents=True, exist_ok=True)
    written = []
    for folder in FOLDERS:
        for source in sorted(folder.glob("*.vtp")):
            target = OUT / f"{source.stem}.stl"
            if target in written:
                continue  # the same name in an earlier folder
            decimate(read_mesh(source), MAX_FACES).export(target, file_type="stl")
            written.append(target)
    return written


if __name__ == "__main__":
    files = build_geometry()
    print(f"wrote {len(files)} meshes to {OUT} ({sum(f.stat().st_size for f in files) / 1e6:.1f} MB)")
