"""Meshcat playback (compatibility module): the code lives in :mod:`pipeline.playback`.

``pipeline.viewer`` keeps the names it has always exported (``animate``, ``write_html``,
``serve``, ``playback_from_results``, ...) for scripts that import them from here;
``python -m pipeline.viewer --bridge`` still runs the localhost server.
"""

from __future__ import annotations

import sys

from pipeline.playback.meshes import MAX_FACES, decimate_for_display, display_mesh, geometry_mesh  # noqa: F401
from pipeline.playback.page import view_controls, write_html  # noqa: F401
from pipeline.playback.results import (  # noqa: F401
    brace_torque_arrow,
    controlled_by_phase,
    corrected_forces,
    grf_arrows,
    knee_contact_arrows,
    playback_from_results,
    playback_scene,
    read_trial,
)
from pipeline.playback.scene import (  # noqa: F401
    ARROW_COLORS,
    FORCE_EPS,
    FORCE_SCALE,
    HEAD_LENGTH,
    KNEE_FORCE_SCALE,
    ROOT,
    ArrowStyle,
    OfflineWindow,
    animate,
    arrow_length,
    arrow_parts,
    arrow_tracks,
    build_animation,
    frame_times,
    load_geometry,
    offline_visualizer,
    resample_configurations,
    resample_vectors,
    rotation_y_to,
    scene_bounds,
)
from pipeline.playback.server import LOCALHOST, serve, start_server  # noqa: F401


def _controlled_adduction(h5, time):
    """The closed-loop adduction angle (rad) on ``time`` by gait phase (see ``controlled_by_phase``)."""
    return controlled_by_phase(h5, time, "theta")


_corrected_forces = corrected_forces

if __name__ == "__main__":
    from pipeline.playback.server import _bridge_main

    if "--bridge" in sys.argv[1:]:
        _bridge_main(sys.argv[1:])
    else:
        sys.exit("usage: python -m pipeline.viewer --bridge [--port N]   (use `unloader view` to play a results file)")
