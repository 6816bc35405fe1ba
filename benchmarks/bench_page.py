"""Long trials stay light: the playback page of a 10,000-frame trial (issue #14, goal 4).

The trial: subject01 (the shipped whole-body model, brace on) walking for 100 s — 10,000
kinematic frames at 100 Hz, both ground reactions at 600 Hz (60,000 samples each, centre of
pressure moving along each foot), medial/lateral knee forces before and after the
correction, and the controller's commanded brace torque, written as a results file laid
out as ``pipeline.results`` writes it. Synthetic but shaped like gait (each coordinate of
the shipped trial repeated cycle after cycle with a forward walk, so every body moves in
every frame); the shipped trial is only 1.2 s.

Measured, in one process, alternating rounds:

- **page**: ``pipeline.playback.results.playback_from_results`` from the results file to the
  written standalone page (the model loaded once beforehand, as the page loads it:
  :func:`pipeline.playback.display_geometry.display_model`): read, resample to the 30 fps
  display rate, kinematics, arrows, meshes, encoding;
- **baseline**: the same scene with the animation lowered by meshcat's own
  ``meshcat.animation.Animation`` (one key dict per frame and property, float64), the
  encoding the page used before.

Goals: page ≤ 5 MB and median build ≤ 1 s; the ratio to the baseline is printed too.
Exits non-zero when a goal is missed. Timing on a shared machine is noisy: the medians
and min/max of ``--rounds`` rounds (default 5) are printed.

    python benchmarks/bench_page.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

FRAMES, RATE_HZ, GRF_RATE_HZ = 10_000, 100.0, 600.0
GOAL_BYTES, GOAL_SECONDS = 5_000_000, 1.0


def synthetic_results(path: Path, brace_model) -> Path:
    """A 10,000-frame results file (see the module docstring)."""
    strings = h5py.string_dtype()
    names = list(brace_model.coordinate_names)
    time = np.arange(FRAMES) / RATE_HZ
    period = 1.2
    phase = 2 * np.pi * time / period
    q = np.zeros((FRAMES, len(names)))
    for k, name in enumerate(names):  # a gait-like swing of every rotational coordinate
        if brace_model.rotational[k]:
            side = np.pi if name.endswith("_l") else 0.0
            q[:, k] = 0.25 * np.sin(phase + side + 0.3 * k)
    q[:, names.index("knee_angle_r")] = -0.6 * (1 - np.cos(phase)) / 2
    q[:, names.index("knee_angle_l")] = -0.6 * (1 - np.cos(phase + np.pi)) / 2
    q[:, names.index("pelvis_tx")] = 1.3 * time  # walking forward at 1.3 m/s
    q[:, names.index("pelvis_ty")] = 0.95
    t_grf = np.arange(int(FRAMES / RATE_HZ * GRF_RATE_HZ)) / GRF_RATE_HZ
    mcf = 2000 * np.clip(np.sin(phase), 0, None) + 100
    with h5py.File(path, "w") as h5:
        prov = h5.create_group("provenance")
        prov.attrs.update(trial="bench/long_walk", model="subject01")
        dyn = h5.create_group("dynamics")
        dyn["time"], dyn["q"] = time, q
        dyn.create_dataset("coordinate_names", data=np.array(names, dtype=object), dtype=strings)
        for k, (name, body, shift) in enumerate((("right", "calcn_r", 0.0), ("left", "calcn_l", np.pi))):
            load = h5.create_group(f"ingest/external_loads/{k}")
            load.attrs.update(name=name, body=body, force_expressed_in="ground", point_expressed_in="ground")
            on = np.clip(np.sin(2 * np.pi * t_grf / period + shift), 0, None)
            load["time"] = t_grf
            load["force"] = np.column_stack([40 * on, 800 * on, 5 * on])
            load["point"] = np.column_stack([1.3 * t_grf + 0.1 * on, np.zeros_like(t_grf), np.full_like(t_grf, 0.1 if k == 0 else -0.1)])
            load["torque"] = np.zeros((len(t_grf), 3))
        contact = h5.create_group("contact")
        contact["time"], contact["MCF"], contact["LCF"] = time, mcf, 0.4 * mcf
        chosen = h5.create_group("unloading/chosen")
        chosen["MCF"], chosen["LCF"] = 0.6 * mcf, 0.8 * mcf
        control = h5.create_group("control")
        t_control = np.arange(0, 2 * period, 1 / 2000.0)
        control["time"] = t_control
        control["theta"] = 0.02 * np.sin(2 * np.pi * t_control / period)
        control["torque_command"] = 15 * np.sin(2 * np.pi * t_control / period)
        control.attrs["period_s"] = period
        h5.create_group("ingest/events").attrs["cycle_start"] = 0.0
    return path


def build_page(results: Path, out: Path, brace_model) -> int:
    from pipeline.playback.results import playback_from_results

    return playback_from_results(results, html=out, brace_model=brace_model)[1]


def build_baseline(results: Path, out: Path, brace_model) -> int:
    """The same scene, the animation lowered by meshcat's Animation (the former encoding)."""
    import meshcat.animation as ma
    from meshcat.path import Path as MeshcatPath

    from pipeline.playback import scene
    from pipeline.playback.page import write_html
    from pipeline.playback.results import playback_scene

    original = scene.SetKeyframeAnimation

    class MeshcatAnimation(original):
        def lower(self):
            animation = ma.Animation(default_framerate=self.animation.fps)
            for node, tracks in self.animation.clips.items():
                path = MeshcatPath(("meshcat", scene.ROOT, *node.split("/")))
                clip = animation.clips.setdefault(path, ma.AnimationClip(fps=self.animation.fps))
                for prop, values in tracks.items():
                    jstype = scene.KeyframeAnimation.TYPES[prop]
                    rows = values.tolist()
                    clip.tracks[prop] = ma.AnimationTrack(prop, jstype, list(range(len(rows))), rows)
            return {"type": "set_animation", "path": "", "animations": animation.lower(),
                    "options": {"play": self.play, "repetitions": self.repetitions}}

    scene.SetKeyframeAnimation = MeshcatAnimation
    try:
        vis, trial, views = playback_scene(results, brace_model=brace_model)
        return write_html(vis, out, title=trial["name"], views=views)[1]
    finally:
        scene.SetKeyframeAnimation = original


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    from pipeline.playback.display_geometry import display_model

    brace_model = display_model("subject01")  # what the page loads: visuals read from the URDF, no BVHs
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        results = synthetic_results(tmp / "long.h5", brace_model)
        build_page(results, tmp / "warm.html", brace_model)  # warm: imports, mesh cache
        times = {"page": [], "baseline": []}
        sizes = {}
        for _ in range(args.rounds):
            for name, build in (("page", build_page), ("baseline", build_baseline)):
                start = time.perf_counter()
                sizes[name] = build(results, tmp / f"{name}.html", brace_model)
                times[name].append(time.perf_counter() - start)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"trial: {FRAMES} frames at {RATE_HZ:g} Hz ({FRAMES / RATE_HZ:g} s), GRF at {GRF_RATE_HZ:g} Hz; "
          f"{args.rounds} alternating rounds")
    for name in times:
        print(f"  {name:9s} median {med[name]:.3f} s (min {min(times[name]):.3f}, max {max(times[name]):.3f}), "
              f"{sizes[name] / 1e6:.2f} MB")
    print(f"  ratio baseline/page: time {med['baseline'] / med['page']:.1f}x, size {sizes['baseline'] / sizes['page']:.1f}x")
    ok_size, ok_time = sizes["page"] <= GOAL_BYTES, med["page"] <= GOAL_SECONDS
    print(f"goal page <= {GOAL_BYTES / 1e6:g} MB: {sizes['page'] / 1e6:.2f} MB {'ok' if ok_size else 'MISSED'}; "
          f"goal median build <= {GOAL_SECONDS:g} s: {med['page']:.3f} s {'ok' if ok_time else 'MISSED'}")
    return 0 if ok_size and ok_time else 1


if __name__ == "__main__":
    sys.exit(main())
