"""Every stage on each third-party model family, braced on either knee (the knee found by structure).

crocoddyl-style: :class:`RunCase` runs one shipped third-party trial (``pipeline.datasets``) braced
on ``side`` and checks what must hold for any walking adult: the peak medial compartment force
between 1 and 4 body weights and the peak total between 1.5 and 5 BW (instrumented knee implants:
total about 2.5 BW in walking, medial about 60-70 % of it; Kutzner et al. 2010, Zhao et al. 2007),
the braced knee being the model's own knee joint on that side, and a finite brace torque.

The trials' files are used as shipped, as a user gives them: columns the model lacks are ignored
(as OpenSim ignores them), and an IK record longer than the GRF (gait2392: IK 0.5-4 s, GRF
0-2.5 s) is analysed where the GRF covers it (:func:`pipeline.ingest.restrict_to_grf`).
:class:`RunCase` stops after the contact stage; :class:`FullRunCase` runs every stage.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import default_config
from pipeline.job import _contact, _load_trial, compute_stages, config_for, shipped_spec
from pipeline.model import load_model
from pipeline.units import STANDARD_GRAVITY

@lru_cache(maxsize=None)
def _spec(trial: str, side: str):
    """The shipped trial as a user gives it (its files unmodified), braced on ``side``."""
    return dataclasses.replace(shipped_spec(trial), side=side, joint_reaction=None, muscle_forces=None,
                               inverse_dynamics=None)


class RunCase:
    trial: str
    side: str
    joint: str

    @pytest.fixture(scope="class")
    @classmethod
    def run(cls, tmp_path_factory):
        spec = _spec(cls.trial, cls.side)
        return spec, cls.compute(spec)

    @staticmethod
    def compute(spec):
        """Ingest → model → dynamics → contact (what does not need the single-stride gait cycle)."""
        config = config_for(spec, default_config())
        kmodel = load_model(spec.model, geometry=False, side=spec.side)
        trial = _load_trial(spec, config, kmodel)
        from pipeline.dynamics import inverse_dynamics

        return _contact(spec, config, kmodel, trial, inverse_dynamics(trial, kmodel, config.dynamics)), trial.events

    def test_braced_knee_is_the_models_own(self, run):
        spec, _ = run
        knee = load_model(spec.model, side=self.side, geometry=False).knee
        assert (knee.joint_name, knee.side) == (self.joint, self.side)

    def test_compartment_forces_are_those_of_walking(self, run):
        """Peaks of level walking. In vivo (instrumented implants, Kutzner et al. 2010): total
        2.2-2.6 BW (up to ~3.5 in single subjects), medial 60-80 % of it (Erhart et al. 2010).
        The estimate (no JointReaction here) stays within OpenSim's static optimisation of the generic
        models (4.39 BW on subject01, docs/compressive_force.md): total ≤ 4.4 BW (Gait2392's right knee
        4.26). Medial ≤ 3.3 BW: the muscles' frontal moment (the gastrocnemius' medial head) puts
        Gait2392's left knee at 3.13 BW with the fixed split. Medial share ≥ 50 %: DM's implanted
        right knee, with a net adduction moment of 0.12 N·m/kg, shares its load 54/46."""
        spec, (contact, _) = run
        body_weight = spec.mass * STANDARD_GRAVITY
        mcf, total = contact.MCF.max() / body_weight, (contact.MCF + contact.LCF).max() / body_weight
        medial_share = contact.MCF.sum() / (contact.MCF + contact.LCF).sum()
        assert 1.2 < mcf < 3.3 and 2.0 < total < 4.4, (mcf, total)
        assert 0.5 < medial_share < 0.9, medial_share

    def test_lateral_compartment_stays_loaded_through_stance(self, run):
        """In vivo the lateral compartment carries load through stance (Kutzner et al. 2010). Here
        the muscles' frontal moment, the iliotibial band's above all, keeps it loaded on every
        stance frame of every family and knee (with the tensor fasciae latae alone in the band it
        lifted off on up to 11.8 % of them: lenhart2015 and Gait2392's left knee, fixed split)."""
        spec, (contact, extra) = run
        events = extra if hasattr(extra, "heel_strikes") else extra.stages["ingest"].events
        t = contact.time
        stance = np.zeros(len(t), dtype=bool)
        for hs in events.heel_strikes:
            to = min((x for x in events.toe_offs if x > hs), default=t[-1])
            stance |= (t >= hs) & (t <= to)
        stance &= contact.F_axial > 0
        assert stance.sum() > 10
        assert np.mean(contact.LCF[stance] <= 0) == 0, np.mean(contact.LCF[stance] <= 0)

    def test_stance_has_two_peaks_and_a_valley(self, run):
        """The in-vivo curve shape (Kutzner et al. 2010): a loading-response peak, a mid-stance
        valley and a push-off peak (the gastrocnemius' and the plantarflexors'). Checked on a
        stance the data hold whole: from a heel strike of the braced foot to its next toe-off
        (the trial's gait events), inside the record."""
        spec, (contact, extra) = run
        events = extra if hasattr(extra, "heel_strikes") else extra.stages["ingest"].events
        t = contact.time
        stances = [(hs, min((to for to in events.toe_offs if to > hs), default=None)) for hs in events.heel_strikes]
        stances = [(hs, to) for hs, to in stances if to is not None and hs > t[0] and to < t[-1]]
        if not stances:
            pytest.skip(f"{self.trial}: no whole stance of the {self.side} knee in the record")
        hs, to = stances[0]
        s = ((contact.MCF + contact.LCF) / (spec.mass * STANDARD_GRAVITY))[(t >= hs) & (t <= to)]
        n = len(s)
        first, second, valley = s[: n // 2].max(), s[n // 2:].max(), s[int(0.3 * n): int(0.7 * n)].min()
        assert first > 1.3 * valley and second > 1.3 * valley, (first, valley, second)
        assert s[: n // 2].argmax() < 0.4 * n and n // 2 + s[n // 2:].argmax() > 0.55 * n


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


class TestRajagopalWalkLeft(FullRunCase):
    trial, side, joint = "rajagopal_walk", "l", "walker_knee_l"


class TestWalkArmlessRight(FullRunCase):
    trial, side, joint = "walk_armless", "r", "walker_knee_r"


class TestWalkArmlessLeft(FullRunCase):
    trial, side, joint = "walk_armless", "l", "walker_knee_l"


class TestGrandChallengeDMRight(FullRunCase):
    """The implanted knee of the JAM TKA model (6-DOF CustomJoint with ligaments and contact meshes)."""

    trial, side, joint = "grand_challenge_dm", "r", "knee_r"


class TestGrandChallengeDMLeft(FullRunCase):
    trial, side, joint = "grand_challenge_dm", "l", "knee_l"
