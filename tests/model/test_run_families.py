"""Every stage on each third-party model family, braced on either knee (the knee found by structure).

crocoddyl-style: :class:`RunCase` runs one shipped third-party trial (``pipeline.datasets``) braced
on ``side`` and checks what must hold for any walking adult: the peak medial compartment force
between 1 and 4 body weights and the peak total between 1.5 and 5 BW (instrumented knee implants:
total about 2.5 BW in walking, medial about 60-70 % of it; Kutzner et al. 2010, Zhao et al. 2007),
the braced knee being the model's own knee joint on that side, and a finite brace torque.

The kinematics are first reduced to what this branch's reader accepts (columns the model has,
``nColumns`` made consistent, rows inside the GRF record): OpenSim itself ignores the extra columns
and header mismatch; reading them as OpenSim does is issue #11 item 4 (the ``ingest`` work).
Left walker-knee trials stop after the contact stage (:class:`RunCase`; :class:`FullRunCase` runs
every stage): their single
heel strike of the left foot needs the single-stride gait cycle (issue #11 item 3).
"""

from __future__ import annotations

import dataclasses
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from _mirror import _read_table, _write_table

from pipeline.config import default_config
from pipeline.job import _contact, _load_trial, compute_stages, config_for, shipped_spec
from pipeline.model import load_model
from pipeline.model.osim import read_osim
from pipeline.units import STANDARD_GRAVITY

GRF_END = {"gait2392_walk1": 2.5}  # s: the IK runs to 4 s, the GRF record to 2.5 s


def _readable(src: Path, dst: Path, coordinates: set[str], t_max: float | None) -> Path:
    header, labels, data = _read_table(src)
    keep = [k for k, label in enumerate(labels) if k == 0 or label in coordinates or
            (label.count("/") >= 3 and label.split("/")[-2] in coordinates)]
    data = data[:, keep]
    if t_max is not None:
        data = data[data[:, 0] <= t_max]
    header = [re.sub(r"nRows=\d+", f"nRows={len(data)}", re.sub(r"nColumns=\d+", f"nColumns={len(keep)}", h)) for h in header]
    _write_table(dst, header, [labels[k] for k in keep], data)
    return dst


@lru_cache(maxsize=None)
def _spec(trial: str, side: str, tmp: Path):
    spec = dataclasses.replace(shipped_spec(trial), side=side, joint_reaction=None, muscle_forces=None,
                               inverse_dynamics=None)
    coordinates = {c.name for c in read_osim(spec.model).coordinates}
    kinematics = _readable(spec.kinematics, tmp / f"{trial}_{side}_{spec.kinematics.name}", coordinates, GRF_END.get(trial))
    return dataclasses.replace(spec, kinematics=kinematics)


class RunCase:
    trial: str
    side: str
    joint: str

    @pytest.fixture(scope="class")
    @classmethod
    def run(cls, tmp_path_factory):
        spec = _spec(cls.trial, cls.side, tmp_path_factory.mktemp(f"{cls.trial}_{cls.side}"))
        return spec, cls.compute(spec)

    @staticmethod
    def compute(spec):
        """Ingest → model → dynamics → contact (what does not need the single-stride gait cycle)."""
        config = config_for(spec, default_config())
        kmodel = load_model(spec.model, geometry=False, side=spec.side)
        trial = _load_trial(spec, config, kmodel)
        from pipeline.dynamics import inverse_dynamics

        return _contact(spec, config, kmodel, trial, inverse_dynamics(trial, kmodel, config.dynamics)), None

    def test_braced_knee_is_the_models_own(self, run):
        spec, _ = run
        knee = load_model(spec.model, side=self.side, geometry=False).knee
        assert (knee.joint_name, knee.side) == (self.joint, self.side)

    def test_compartment_forces_are_those_of_walking(self, run):
        """Peaks of level walking. In vivo (instrumented implants, Kutzner et al. 2010): total
        2.2-2.6 BW (up to ~3.5 in single subjects), medial 60-80 % of it (Erhart et al. 2010).
        The estimate (no JointReaction here) runs 10-30 % above OpenSim's static optimisation on
        none of these and below it on subject01 (docs/compressive_force.md): total ≤ 4.2 BW."""
        spec, (contact, _) = run
        body_weight = spec.mass * STANDARD_GRAVITY
        mcf, total = contact.MCF.max() / body_weight, (contact.MCF + contact.LCF).max() / body_weight
        medial_share = contact.MCF.sum() / (contact.MCF + contact.LCF).sum()
        assert 1.2 < mcf < 3.0 and 2.0 < total < 4.2, (mcf, total)
        assert 0.55 < medial_share < 0.9, medial_share

    def test_stance_has_two_peaks_and_a_valley(self, run):
        """The in-vivo curve shape (Kutzner et al. 2010): a loading-response peak, a mid-stance
        valley and a push-off peak (the gastrocnemius' and the plantarflexors'). Checked on a
        stance the data hold whole (total > 0.3 BW, starting and ending inside the record)."""
        spec, (contact, _) = run
        total = (contact.MCF + contact.LCF) / (spec.mass * STANDARD_GRAVITY)
        stances = [(a, b) for a, b in _runs(total > 0.3) if a > 0 and b < len(total)]
        if not stances:
            pytest.skip(f"{self.trial}: no whole stance of the {self.side} knee in the record")
        a, b = max(stances, key=lambda ab: ab[1] - ab[0])
        s = total[a:b]
        n = len(s)
        first, second, valley = s[: n // 2].max(), s[n // 2:].max(), s[int(0.3 * n): int(0.7 * n)].min()
        assert first > 1.3 * valley and second > 1.3 * valley, (first, valley, second)
        assert s[: n // 2].argmax() < 0.4 * n and n // 2 + s[n // 2:].argmax() > 0.55 * n



def _runs(mask):
    """(start, end) index pairs of the True runs of a boolean array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2]))


class FullRunCase(RunCase):
    """Every stage (``compute_stages``): the brace torque too."""

    @staticmethod
    def compute(spec):
        outputs = compute_stages(spec, default_config())
        return outputs.stages["contact"], outputs

    def test_brace_torque_is_found(self, run):
        _, (_, outputs) = run
        torque = outputs.stages["control_sweep"].smallest_t_max_nm
        assert np.isfinite(torque) and 0 < torque < 200
        assert outputs.provenance["side"] == self.side


class TestGait2392Right(FullRunCase):
    trial, side, joint = "gait2392_walk1", "r", "knee_r"


class TestGait2392Left(FullRunCase):
    trial, side, joint = "gait2392_walk1", "l", "knee_l"


class TestRajagopalWalkRight(FullRunCase):
    trial, side, joint = "rajagopal_walk", "r", "walker_knee_r"


class TestRajagopalWalkLeft(RunCase):
    trial, side, joint = "rajagopal_walk", "l", "walker_knee_l"


class TestWalkArmlessRight(FullRunCase):
    trial, side, joint = "walk_armless", "r", "walker_knee_r"


class TestWalkArmlessLeft(RunCase):
    trial, side, joint = "walk_armless", "l", "walker_knee_l"
