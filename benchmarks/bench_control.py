"""Time one knee-coupled control step, and the control stage and torque sweep per trial, in-process.

Goal (issue #12): one coupled control step under 50 µs. The step is timed as whole scalar
closed-loop simulations (:func:`pipeline.control.simulate.simulate_aba`, 3 gait cycles at 2 kHz
on the shipped subject01_walk1's own θ_des and knee: every step evaluates the controller, the
knee's contact moment with its settling solved by Newton, ABA and the hinge stops) divided by
the number of steps: the compiled loop the control stage runs and, beside it, the Python loop
with one ``pin.aba`` call per step it reproduces to the bit (:func:`simulate_aba_python`). In
the same run, alternating rounds: a bare ``pin.aba`` call on the same 1-DOF model (the floor),
the uncoupled step (the paper's free plant), and the vectorised coupled step per row for a
batch of 1000 perturbed knees. Then (issue #14) the control stage and the torque sweep of each
shipped trial as a warm batch worker runs them (nothing remembered from the round before),
against the budget of ``STAGE_BUDGET_MS`` for the two together. Medians of ≥ 5 rounds with
min/max; the ratio to bare ABA is printed (the machine is shared: ratios are what stays
comparable). Exits non-zero when the median coupled step is over 50 µs.

Run:  PYTHONPATH=. /work/venv/bin/python benchmarks/bench_control.py
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time

import numpy as np
import pinocchio as pin

GOAL_US = 50.0
STAGE_BUDGET_MS = 50.0  # issue #14: control stage + torque sweep per trial (a fourth of the 0.2 s per trial)
ROUNDS = 7
ABA_BLOCK = 20000


def _stats(samples):
    return statistics.median(samples), min(samples), max(samples)


def main() -> int:
    from pipeline.config import default_config
    from pipeline.control.disturbance import default_disturbance
    from pipeline.control.knee import perturbed_cycle, sample_box
    from pipeline.control.plant import FrontalPlant
    from pipeline.control.simulate import prepare, simulate_aba, simulate_aba_python, simulate_batch
    from pipeline.job import compute_stages, shipped_spec

    config = default_config()
    cfg = config.control
    inputs = dict(compute_stages(shipped_spec("subject01_walk1"), config).control_inputs)
    time_c, theta_des = inputs.pop("time"), inputs.pop("theta_des")
    kw = {k: inputs[k] for k in ("omega_eta", "omega_zeta", "inertia", "knee", "hard_stop")}
    coupled = prepare(time_c, theta_des, cfg, **kw)
    free = dataclasses.replace(coupled, knee=None, feedforward=0.0)
    d = default_disturbance(coupled.t0 + coupled.time, coupled.period, cfg.disturbance, cfg.rho_nm, t0=coupled.t0)[0]
    steps = coupled.time.size
    batch_setup = prepare(time_c, theta_des, cfg, plant_knee=perturbed_cycle(kw["knee"], sample_box(cfg.uncertainty, 1000, 0)),
                          n_cycles=1, **kw)
    d_batch = default_disturbance(batch_setup.t0 + batch_setup.time, batch_setup.period, cfg.disturbance, cfg.rho_nm,
                                  seeds=range(1000), t0=batch_setup.t0)

    plant = FrontalPlant(coupled.inertia)
    q, v, tau = np.zeros(1), np.zeros(1), np.ones(1)
    model, data = plant.model, plant.data

    rows = {"aba": [], "coupled": [], "python": [], "free": [], "batch": []}
    for _ in range(ROUNDS):  # alternating rounds: every variant sees the same machine load
        start = time.perf_counter_ns()
        for _ in range(ABA_BLOCK):
            pin.aba(model, data, q, v, tau)
        rows["aba"].append((time.perf_counter_ns() - start) / ABA_BLOCK / 1e3)
        for name, setup, run in (("coupled", coupled, simulate_aba), ("python", coupled, simulate_aba_python),
                                 ("free", free, simulate_aba)):
            start = time.perf_counter_ns()
            run(setup, d, t_max=cfg.t_max_nm)
            rows[name].append((time.perf_counter_ns() - start) / steps / 1e3)
        start = time.perf_counter_ns()
        simulate_batch(batch_setup, d_batch, t_max=np.inf)
        rows["batch"].append((time.perf_counter_ns() - start) / batch_setup.time.size / 1000 / 1e3)

    aba = statistics.median(rows["aba"])
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}; {ROUNDS} alternating rounds; "
          f"subject01_walk1, {steps} steps at {cfg.sample_rate_hz:g} Hz per simulation")
    print(f"{'what':62s} {'median µs':>10s} {'min':>8s} {'max':>8s} {'÷ bare ABA':>11s}")
    labels = {
        "aba": "bare pin.aba (1-DOF model) [floor]",
        "coupled": "coupled step: controller + knee contact (Newton) + ABA + stops",
        "python": "the same step in Python, one pin.aba call (the reference)",
        "free": "uncoupled step (the paper's free plant)",
        "batch": "vectorised coupled step, per row of 1000 perturbed knees",
    }
    for name, label in labels.items():
        med, lo, hi = _stats(rows[name])
        print(f"{label:62s} {med:10.3f} {lo:8.3f} {hi:8.3f} {med / aba:11.1f}")
    step = statistics.median(rows["coupled"])
    ok = step < GOAL_US
    print(f"coupled step {step:.2f} µs = {step / aba:.1f}x bare ABA, {statistics.median(rows['python']) / step:.0f}x "
          f"faster than the Python loop; goal < {GOAL_US:g} µs: {'met' if ok else 'NOT met'}")
    stages_per_trial(config)
    return 0 if ok else 1


def stages_per_trial(config) -> None:
    """The control stage and the torque sweep of each shipped trial, warm, every memory cleared per round."""
    from pipeline.control import control_stage, simulate, torque_sweep
    from pipeline.control import knee as knee_module
    from pipeline.datasets import shipped_trials
    from pipeline.job import compute_stages, shipped_spec

    trials = {}
    for name in shipped_trials():
        inputs = dict(compute_stages(shipped_spec(name), config).control_inputs)
        trials[name] = (inputs.pop("time"), inputs.pop("theta_des"), inputs)
    samples = {name: {"control": [], "sweep": []} for name in trials}
    for _ in range(ROUNDS):
        for name, (t, theta_des, inputs) in trials.items():  # trials alternate within a round
            for memory in (simulate._PREPARED, simulate._SHARED, simulate._BOX, knee_module._UNBRACED):
                memory.clear()  # as a new trial in a batch worker
            start = time.perf_counter()
            control_stage(t, theta_des, config.control, **inputs)
            middle = time.perf_counter()
            torque_sweep(t, theta_des, config.control, **inputs)
            samples[name]["control"].append(1e3 * (middle - start))
            samples[name]["sweep"].append(1e3 * (time.perf_counter() - middle))
    print(f"\nper trial, warm, {ROUNDS} rounds [ms]: median (min–max)")
    for name, stage in samples.items():
        total = [a + b for a, b in zip(stage["control"], stage["sweep"])]
        text = "  ".join(f"{label} {statistics.median(v):6.1f} ({min(v):.1f}–{max(v):.1f})"
                         for label, v in (("control", stage["control"]), ("sweep", stage["sweep"]), ("both", total)))
        print(f"{name:26s} {text}   budget {STAGE_BUDGET_MS:g} ms: {'met' if statistics.median(total) <= STAGE_BUDGET_MS else 'not met'}")


if __name__ == "__main__":
    sys.exit(main())
