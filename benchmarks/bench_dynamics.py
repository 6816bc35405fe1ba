"""Benchmark of the dynamics stage against OpenSim 4.6's InverseDynamicsTool and a bare RNEA loop.

    python benchmarks/bench_dynamics.py [--frames 10000] [--repeat 5]

For the shipped trial (subject01 walk1, Gait2354, 0.4–1.6 s, 73 frames) and for a long one
(the same frames repeated to ``--frames``), times

- ``ours``: :func:`pipeline.dynamics.inverse_dynamics` (coordinate filtering and splines,
  GRF interpolation, one RNEA and one Jacobian call per frame, GRF added through Jᵀ,
  knee/hip wrenches), trial and model loaded;
- ``opensim``: ``InverseDynamicsTool.run()`` on the same data (the shipped files; for the
  long trial files written here), model loaded, 6 Hz (skipped with a message when
  ``import opensim`` fails); it reads its IK and GRF files inside ``run``. Its output is
  compared with ours (worst column, RMS % of peak);
- ``floor``: a bare ``pin.rnea(model, data, q, v, a, fext)`` loop over the same frames, the
  ground reaction wrenches built beforehand;
- ``parallel``: ``pin.rneaInParallel`` with a ModelPool (information: no fext, no data.f).
- ``ours (ID)``: :func:`pipeline.dynamics.generalized_forces`, what OpenSim's tool computes, as
  it runs by default (the bare RNEA on two threads for a long trial outside a batch worker,
  :func:`pipeline.dynamics.rnea_threads`), and ``ours (ID, 1 thread)`` with one thread (as in a
  batch worker): the goals are checked on the one-thread figure, the default one is printed.
  Long trials (≥ ``pipeline.dynamics_kernels.COMPILED_FROM_FRAMES`` frames, or once numba is set up in the
  process) take the compiled multi-column spline and filter solves; the report says whether they ran.

The long trial's GRF is sampled at 600 Hz, the shipped force plates' rate: its kinematic frames
come from OpenSim's resampled grid (repeated addition of the smallest step), 2e-10 s off the GRF
samples, so the GRF spline is solved (as for a real trial). ``GRF paths`` then times the ID of
the long trial with its frames exactly on GRF samples (unfiltered, the spline's values are the
samples: no solve) and with 1000 Hz GRF under 60 Hz frames (off the samples: solved), and says
which path each took. Prints medians [min–max] of ``--repeat`` alternating rounds, per-frame
times (µs) and the ratios opensim/ours and ours/floor; exits 1 when the long trial misses issue
14's compute goals (≥ 200× OpenSim, ≤ 2× the floor) single-threaded.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the OpenSim tool set up as the tests set it up

from pipeline.dynamics import DynamicsConfig, inverse_dynamics, natural_cubic  # noqa: E402
from pipeline.filtering import process_coordinates  # noqa: E402
from pipeline.ingest import load_trial  # noqa: E402
from pipeline.opensim.storage import read_storage, write_columns  # noqa: E402
from pipeline.paths import shipped_file  # noqa: E402
from pipeline.trial import ExternalLoad, Trial  # noqa: E402
from _opensim import inverse_dynamics_tool  # noqa: E402

DATA = "subject01/"
WINDOW = (0.4, 1.6)
MASS, HEIGHT = 72.6, 1.8


def timed(fns: dict, repeat: int) -> dict[str, tuple[float, float, float]]:
    """(median, min, max) wall time (s) of each ``fns[name]()`` over ``repeat`` rounds after one
    warm-up; the functions alternate within each round so that the load of a shared machine
    falls on all of them alike."""
    for fn in fns.values():
        fn()
    times = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: (float(np.median(t)), min(t), max(t)) for name, t in times.items()}


def shipped_trial() -> Trial:
    d = lambda f: shipped_file("datasets", DATA + f)  # noqa: E731
    return load_trial(d("subject01_walk1_ik.mot"), d("subject01_walk1_grf.xml"), mass=MASS, height=HEIGHT,
                      name="subject01_walk1")


GRF_RATE_HZ = 600.0  # the shipped trial's force-plate rate


def long_trial(trial: Trial, frames: int, grf_rate: float = GRF_RATE_HZ) -> Trial:
    """The trial's frames repeated to ``frames`` rows, at t0 + k / rate (the mocap rate, 60 Hz),
    the GRF repeated likewise and sampled at ``grf_rate`` (600 Hz: the force plates' real rate)
    at t0 + j / grf_rate, as files store synchronised records: where a frame falls on a GRF
    sample (600 Hz: every one) both times are the same number."""
    rate = float(round(1.0 / float(np.mean(np.diff(trial.time)))))
    reps = int(np.ceil(frames / len(trial.time)))
    t0 = float(trial.time[0])
    time_ = t0 + np.arange(frames) / rate
    coords = np.tile(trial.coordinates, (reps, 1))[:frames]
    per_period = int(round(len(trial.time) * grf_rate / rate))  # GRF samples per repeated stretch
    fine = t0 + np.arange(per_period) / grf_rate
    total = reps * per_period
    grf_time = t0 + np.arange(total) / grf_rate
    loads = []
    for load in trial.external_loads:
        # GRF at the fine times (natural cubic, like OpenSim), repeated like the frames
        at = lambda x: np.tile(natural_cubic(load.time, x, np.clip(fine, load.time[0], load.time[-1])),  # noqa: E731
                               (reps, 1))[:total]
        loads.append(ExternalLoad(load.name, load.body, grf_time, at(load.force), at(load.point), at(load.torque)))
    return Trial(f"{trial.name}_x{frames}", time_, list(trial.coordinate_names), coords, loads, MASS, HEIGHT)


def grf_paths(trial: Trial, kmodel, frames: int, repeat: int) -> None:
    """Time the ID (one thread) of the long trial on each GRF interpolation path and say which it took:
    600 Hz GRF filtered (OpenSim's resampled frames, off the samples: solved), unfiltered (the
    frames on the samples: their values, no solve), 1000 Hz GRF under 60 Hz frames (solved)."""
    from pipeline.dynamics import generalized_forces
    from pipeline.filtering import FilterConfig

    cases = {}
    for label, grf_rate, cutoff in (("600 Hz GRF, filtered", GRF_RATE_HZ, 6.0),
                                    ("600 Hz GRF, unfiltered", GRF_RATE_HZ, -1.0),
                                    ("1000 Hz GRF, filtered", 1000.0, 6.0)):
        long = long_trial(trial, frames, grf_rate)
        cfg = DynamicsConfig(filter=FilterConfig(cutoff_hz=cutoff), start_time=long.time[0], end_time=long.time[-1])
        t = generalized_forces(long, kmodel, cfg)[0]
        lt = long.external_loads[0].time
        at = np.clip(t, lt[0], lt[-1])
        on = np.minimum(np.searchsorted(lt, at), len(lt) - 1)
        off = np.abs(lt[on] - at)
        path = "on the samples: no solve" if not off.any() else f"off the samples (≤ {off.max():.1e} s): solve"
        cases[f"{label} ({path})"] = (lambda long=long, cfg=cfg: one_thread(generalized_forces, long, kmodel, cfg))
    stats = timed(cases, repeat)
    print(f"\nGRF paths, long trial ({frames} frames), ID compute on one thread:")
    for name, (med, lo, hi) in stats.items():
        print(f"  {name:70s} {med * 1e3:8.2f} ms [{lo * 1e3:.2f}–{hi * 1e3:.2f}]")


def rnea_inputs(trial: Trial, kmodel, cfg: DynamicsConfig):
    """(q, v, a) per frame as the stage computes them, for the floor loop."""
    index = [trial.coordinate_names.index(c) for c in kmodel.coordinate_names]
    window = (max(cfg.start_time, trial.time[0]), min(cfg.end_time, trial.time[-1]))
    kin = process_coordinates(trial.time, trial.coordinates[:, index], cfg.filter, window)
    return kmodel.configuration(kin.q, kin.qd, kin.qdd)


def fext_per_frame(model: pin.Model, q, wrenches) -> list:
    """Pinocchio fext (joint frames) for every frame, built before the floor is timed."""
    from pipeline.dynamics import external_wrenches_to_fext

    data = model.createData()
    return [external_wrenches_to_fext(model, data, q[i], [(w.joint, w.wrench[i]) for w in wrenches])
            for i in range(q.shape[0])]


def floor_loop(model: pin.Model, q, v, a, fext):
    """The bare floor: one ``pin.rnea`` with the ground reaction wrenches per frame."""
    data = model.createData()
    for i in range(q.shape[0]):
        pin.rnea(model, data, q[i], v[i], a[i], fext[i])


def parallel_rnea(model: pin.Model, q, v, a, threads: int):
    pool = pin.ModelPool(model, threads)
    qT, vT, aT = (np.asfortranarray(x.T) for x in (q, v, a))
    return lambda: pin.rneaInParallel(threads, pool, qT, vT, aT)


# --------------------------------------------------------------------------- OpenSim


def import_opensim():
    try:
        import opensim

        opensim.Logger.setLevelString("error")
        opensim.Logger.removeFileSink()
        return opensim
    except ImportError as error:
        print(f"opensim not importable ({error}): skipping the OpenSim comparison")
        return None


def write_opensim_inputs(trial: Trial, out: Path) -> tuple[Path, Path]:
    """IK (.mot, radians) and ExternalLoads (.xml + GRF .mot) files of ``trial`` for OpenSim."""
    ik = write_columns(out / "ik.mot", trial.time, trial.coordinate_names, trial.coordinates, name="Coordinates")
    cols, data = [], []
    for load in trial.external_loads:
        prefix = "" if load.name == "right" else "1_"
        for kind, values in (("ground_force_v", load.force), ("ground_force_p", load.point)):
            cols += [f"{prefix}{kind}{axis}" for axis in "xyz"]
            data.append(values)
        cols += [f"{prefix}ground_torque_{axis}" for axis in "xyz"]
        data.append(load.torque)
    write_columns(out / "grf.mot", trial.external_loads[0].time, cols, np.hstack(data), name="grf")
    xml = shipped_file("datasets", DATA + "subject01_walk1_grf.xml").read_text()
    xml = xml.replace("subject01_walk1_grf.mot", str(out / "grf.mot"))
    (out / "grf.xml").write_text(xml)
    return ik, out / "grf.xml"


class quiet_stdout:
    """Silence C++ writes to stdout (InverseDynamicsTool prints the model summary on every run)."""

    def __enter__(self):
        sys.stdout.flush()
        self.saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)

    def __exit__(self, *exc):
        os.dup2(self.saved, 1)
        os.close(self.saved)


def opensim_runner(osim, ik: Path, grf_xml: Path, window, cutoff: float, out: Path):
    """A callable running InverseDynamicsTool once (model loaded beforehand, like our stage)."""
    model = osim.Model(str(shipped_file("datasets", DATA + "subject01_simbody.osim")))
    osim.Logger.removeFileSink()  # again: the sink may be opened lazily, in the tool's working dir

    def run():
        assert inverse_dynamics_tool(osim, model, ik, grf_xml, out, "id.sto", window=window, cutoff_hz=cutoff).run()

    return run


def user_runners(osim, ik: Path, grf_xml: Path, window, out: Path) -> dict:
    """``unloader id MODEL.osim IK GRF.xml -o OUT.sto`` and OpenSim's tool as a user runs them:
    each loads the same .osim, reads the inputs and writes its .sto (one warm process)."""
    from pipeline.inverse_dynamics_tool import run_id

    model_file = shipped_file("datasets", DATA + "subject01_simbody.osim")

    def ours():
        run_id(model_file, ik, grf_xml, out / "ours_id.sto", cutoff_hz=6.0, start=window[0], end=window[1])

    def opensim():
        model = osim.Model(str(model_file))
        assert inverse_dynamics_tool(osim, model, ik, grf_xml, out, "user_id.sto", window=window, cutoff_hz=6.0).run()

    return {"ours (user)": ours, "opensim (user)": opensim}


USER_GOALS = {"shipped trial": 30.0, "long trial": 100.0}  # issue 14: opensim / ours, files included


# --------------------------------------------------------------------------- main


GOALS = {  # issue 14, compute alone: (opensim / ours at least, ours / floor at most)
    "shipped trial": (None, None),
    "long trial": (200.0, 2.0),
}


def one_thread(fn, *args):
    """``fn(*args)`` with the bare RNEA on one thread (as in a batch worker)."""
    from pipeline import dynamics

    saved, dynamics.RNEA_THREADS = dynamics.RNEA_THREADS, 1
    try:
        return fn(*args)
    finally:
        dynamics.RNEA_THREADS = saved


def report(label: str, frames: int, stats: dict[str, tuple[float, float, float]]) -> list[str]:
    """Print medians [min–max]; return the goals missed (checked on the one-thread figure)."""
    from pipeline.dynamics import rnea_threads

    print(f"\n{label}: {frames} frames (median of rounds [min–max])")
    for name, (med, lo, hi) in stats.items():
        print(f"  {name:20s} {med * 1e3:10.2f} ms [{lo * 1e3:.2f}–{hi * 1e3:.2f}]   {med / frames * 1e6:9.2f} µs/frame")
    from pipeline import dynamics_kernels as kernels

    print("  (ours: the dynamics stage, knee/hip loads included; ours (ID): the generalized forces alone,")
    print(f"   what OpenSim's tool computes, bare RNEA on {rnea_threads(frames)} thread(s) by default here;")
    print("   opensim: tool.run() on a loaded model)")
    print(f"  compiled spline/filter solves (pipeline/dynamics_kernels.py): {'used' if kernels.wanted(frames) else 'not used'}"
          f" for {frames} frames (numba {'available' if kernels.available() else 'not available'})")
    want_os, want_floor = GOALS.get(label, (None, None))
    missed = []
    for name in ("ours (ID, 1 thread)", "ours (ID)"):
        ours = stats[name][0]
        checked = name == "ours (ID, 1 thread)"
        tag = "goal" if checked else "information"
        print(f"  {name}:")
        if "opensim" in stats:
            ratio = stats["opensim"][0] / ours
            print(f"    opensim / ours = {ratio:7.1f}x" + (f"   ({tag}: ≥ {want_os:g}x)" if want_os else ""))
            if checked and want_os and ratio < want_os:
                missed.append(f"{label}: opensim/ours {ratio:.1f}x < {want_os:g}x (1 thread)")
        ratio = ours / stats["floor"][0]
        print(f"    ours / floor   = {ratio:7.2f}x   (floor: pin.rnea with fext)" + (f" ({tag}: ≤ {want_floor:g}x)" if want_floor else ""))
        if checked and want_floor and ratio > want_floor:
            missed.append(f"{label}: ours/floor {ratio:.2f}x > {want_floor:g}x (1 thread)")
    print(f"  ours (ID) / parallel = {stats['ours (ID)'][0] / stats['parallel'][0]:7.2f}x   (information: no fext)")
    print(f"  dynamics stage / floor = {stats['ours'][0] / stats['floor'][0]:7.2f}x")
    return missed


def agreement(result, sto: Path) -> str:
    """Worst column of OpenSim's output against ours: RMS difference, % of max(peak, 5)."""
    table = read_storage(sto, rotational=[])
    worst = ("", 0.0)
    for j, name in enumerate(table.columns):
        ours = np.interp(table.time, result.time, result.force(name))
        ref = table.data[:, j]
        err = float(np.sqrt(np.mean((ours - ref) ** 2)) / max(np.abs(ref).max(), 5.0))
        worst = max(worst, (name, err), key=lambda x: x[1])
    return f"{worst[0]} {100 * worst[1]:.2e} % of peak"


def bench(trial: Trial, kmodel, osim, window, repeat: int, label: str, tmp: Path, cutoff=6.0, threads=2,
          files: tuple[Path, Path] | None = None):
    cfg = DynamicsConfig(start_time=window[0], end_time=window[1])
    if cutoff != 6.0:
        from pipeline.filtering import FilterConfig

        cfg = DynamicsConfig(filter=FilterConfig(cutoff_hz=cutoff), start_time=window[0], end_time=window[1])
    from pipeline.dynamics import resample_loads

    result = inverse_dynamics(trial, kmodel, cfg)
    q, v, a = rnea_inputs(trial, kmodel, cfg)
    fext = fext_per_frame(kmodel.model, q, resample_loads(trial.external_loads, result.time, kmodel))
    from pipeline.dynamics import generalized_forces

    fns = {
        "ours": lambda: inverse_dynamics(trial, kmodel, cfg),
        "ours (ID)": lambda: generalized_forces(trial, kmodel, cfg),
        "ours (ID, 1 thread)": lambda: one_thread(generalized_forces, trial, kmodel, cfg),
        "floor": lambda: floor_loop(kmodel.model, q, v, a, fext),
        "parallel": parallel_rnea(kmodel.model, q, v, a, threads),
    }
    if osim is not None:
        out = tmp / label.replace(" ", "_")
        out.mkdir()
        ik, grf_xml = files or write_opensim_inputs(trial, out)
        cwd = os.getcwd()
        os.chdir(out)  # whatever OpenSim writes beside itself stays in the temporary directory
        fns["opensim"] = opensim_runner(osim, ik, grf_xml, window, cutoff, out)
        fns.update(user_runners(osim, ik, grf_xml, window, out))
        try:
            with quiet_stdout():
                stats = timed(fns, repeat)
        finally:
            os.chdir(cwd)
    else:
        stats = timed(fns, repeat)
    missed = report(label, len(result.time), stats)
    if "ours (user)" in stats:
        ratio = stats["opensim (user)"][0] / stats["ours (user)"][0]
        goal = USER_GOALS[label]
        print(f"  as a user runs it (model file, inputs, output): opensim / ours = {ratio:7.1f}x   (goal ≥ {goal:g}x)")
        if ratio < goal:
            missed.append(f"{label}: as a user runs it {ratio:.1f}x < {goal:g}x")
    if osim is not None:
        print(f"  agreement with OpenSim: worst {agreement(result, out / 'id.sto')}")
    return missed


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000, help="frames of the long trial")
    parser.add_argument("--repeat", type=int, default=5, help="timed rounds (median reported, ≥ 5)")
    args = parser.parse_args(argv)

    from pipeline.model import load_model

    t0 = time.perf_counter()
    kmodel = load_model("subject01")
    print(f"model load {1e3 * (time.perf_counter() - t0):.1f} ms; "
          f"nq={kmodel.model.nq}, nv={kmodel.model.nv}, joints={kmodel.model.njoints - 1}")
    trial = shipped_trial()
    osim = import_opensim()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        d = lambda f: shipped_file("datasets", DATA + f)  # noqa: E731
        shipped = (d("subject01_walk1_ik.mot"), d("subject01_walk1_grf.xml"))
        missed = bench(trial, kmodel, osim, WINDOW, args.repeat, "shipped trial", tmp, files=shipped)
        long = long_trial(trial, args.frames)
        if args.frames > 0:
            missed += bench(long, kmodel, osim, (long.time[0], long.time[-1]), args.repeat, "long trial", tmp)
            grf_paths(trial, kmodel, args.frames, args.repeat)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    if missed:
        print("BELOW GOAL: " + "; ".join(missed))
        sys.exit(1)


if __name__ == "__main__":
    main()
