"""The muscle-group compressive-force estimate: closed forms, sign conventions, column matching."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.contact import ContactConfig, knee_loads_from_trial
from pipeline.errors import UnloaderError
from pipeline.knee_compression import (CompressionConfig, compression_from_dynamics, hamstring_force, leg_moments,
                                       muscle_group_forces)

CFG = CompressionConfig()


def test_quadriceps_alone_balances_an_extensor_moment():
    """Loading response: 40 N·m internal extensor, no hip or ankle moment → vasti 40/0.045 N."""
    f = muscle_group_forces(800.0, 40.0, 0.0, 0.0)
    assert float(f.vasti) == pytest.approx(40.0 / 0.045)
    assert float(f.F_axial) == pytest.approx(800.0 + 40.0 / 0.045)
    assert float(f.gastrocnemius) == float(f.hamstrings) == float(f.knee_flexors) == 0.0


def test_gastrocnemius_from_the_ankle_reduces_the_flexors_needed():
    """Push-off: plantarflexor 100 N·m, internal knee flexor 20 N·m. Gastrocnemius 0.35·100/0.05 =
    700 N flexes the knee by 14 N·m; the other 6 N·m need 6/0.03 = 200 N of knee flexors."""
    f = muscle_group_forces(700.0, -20.0, 0.0, -100.0)
    assert float(f.gastrocnemius) == pytest.approx(700.0)
    assert float(f.knee_flexors) == pytest.approx(200.0)
    assert float(f.vasti) == 0.0
    assert float(f.F_axial) == pytest.approx(700.0 + 700.0 + 200.0)


def test_hamstrings_and_rectus_from_the_hip():
    """hamstring_rule 'share': hip extensor 65 N·m → hamstrings 0.5·65/0.065 = 500 N (knee flexion
    15 N·m balanced by the vasti); hip flexor 45 N·m → rectus 0.3·45/0.045 = 300 N (knee extension
    13.5 N·m balanced by flexors)."""
    ext = muscle_group_forces(0.0, 0.0, -65.0, 0.0, CompressionConfig(hamstring_rule="share"))
    assert float(ext.hamstrings) == pytest.approx(500.0) and float(ext.vasti) == pytest.approx(15.0 / 0.045)
    stress = muscle_group_forces(0.0, 0.0, -65.0, 0.0)  # the default: the vasti balance whatever the hamstrings flex
    assert float(stress.vasti) == pytest.approx(float(stress.hamstrings) * CFG.r_ham_knee_m / CFG.r_pt_m)
    flex = muscle_group_forces(0.0, 0.0, 45.0, 0.0)
    assert float(flex.rectus_femoris) == pytest.approx(300.0)
    assert float(flex.knee_flexors) == pytest.approx(300.0 * 0.045 / 0.03)


def _least_squared_stress(m_hip_ext, m_knee_ext, cfg):
    """Static optimisation of four lumped muscles with scipy (no closed form): hamstrings, uniarticular
    hip extensors, vasti, short head; minimal Σ (F/PCSA)², both moments balanced, forces ≥ 0."""
    from scipy.optimize import minimize

    pcsa = np.array([cfg.pcsa_hamstrings_m2, cfg.pcsa_hip_extensors_m2, cfg.pcsa_vasti_m2, cfg.pcsa_knee_flexors_m2])
    hip = np.array([cfg.r_ham_hip_m, cfg.r_hip_extensors_m, 0.0, 0.0])
    knee = np.array([-cfg.r_ham_knee_m, 0.0, cfg.r_pt_m, -cfg.r_ham_knee_m])
    scale = 1.0 / 1000.0  # kN: a well-scaled problem
    result = minimize(
        lambda f: float(np.sum((f / pcsa * 1e-4) ** 2)), np.full(4, 0.1), method="SLSQP", bounds=[(0, None)] * 4,
        constraints=[{"type": "eq", "fun": lambda f: hip @ f - m_hip_ext * scale},
                     {"type": "eq", "fun": lambda f: knee @ f - m_knee_ext * scale}],
        options={"ftol": 1e-14, "maxiter": 500},
    )
    assert result.success, result.message
    return result.x[0] / scale


@pytest.mark.parametrize("m_hip_ext, m_knee_ext", [(60.0, 40.0), (60.0, 5.0), (60.0, 0.0), (60.0, -10.0), (30.0, -60.0),
                                                   (80.0, 90.0), (5.0, 60.0)])
def test_hamstring_force_is_the_minimal_squared_stress_solution(m_hip_ext, m_knee_ext):
    """The closed form equals a numerical static optimisation (scipy SLSQP) of the same four lumped
    muscles, on either side of the knee's need (extensor, none, flexor, the hamstrings alone)."""
    assert float(hamstring_force(m_hip_ext, m_knee_ext, CFG)) == pytest.approx(_least_squared_stress(m_hip_ext, m_knee_ext, CFG), rel=1e-4, abs=0.05)


def test_hamstrings_yield_the_hip_extension_while_the_knee_needs_extension():
    """Loading response: the more the knee needs its extensors, the less of the hip extensor moment
    the hamstrings (knee flexors, antagonists there) take — none once the knee's need is large —
    and once the knee needs enough flexion (15 N·m here) they take more than the fixed share, all of it
    beyond 28 N·m. No hip extension, no hamstrings."""
    knee = np.linspace(-60.0, 200.0, 261)  # N·m; 60 N·m of hip extension is all the gluteals' beyond 186 N·m
    f = hamstring_force(60.0, knee, CFG)
    assert np.all(np.diff(f) <= 1e-9) and f[-1] == 0.0 and f[0] == pytest.approx(60.0 / CFG.r_ham_hip_m)
    share = hamstring_force(60.0, knee, CompressionConfig(hamstring_rule="share"))
    assert np.all(share == pytest.approx(0.5 * 60.0 / 0.065))
    assert np.all(f[knee >= 0] < share[knee >= 0]) and np.all(f[knee <= -15] > share[knee <= -15])
    assert float(hamstring_force(-20.0, -40.0, CFG)) == 0.0


def test_cocontraction_adds_both_ways():
    c = CompressionConfig(cocontraction=0.1)
    base, co = muscle_group_forces(0.0, 40.0, 0.0, 0.0), muscle_group_forces(0.0, 40.0, 0.0, 0.0, c)
    assert float(co.F_axial - base.F_axial) == pytest.approx(4.0 / 0.045 + 4.0 / 0.03)


def test_muscles_only_add_compression():
    rng = np.random.default_rng(0)
    f = muscle_group_forces(rng.normal(500, 300, 200), rng.normal(0, 40, 200), rng.normal(0, 50, 200), rng.normal(-40, 40, 200))
    for part in (f.gastrocnemius, f.hamstrings, f.rectus_femoris, f.vasti, f.knee_flexors):
        assert np.all(part >= 0)
    assert np.all(f.F_axial >= f.intersegmental)


@pytest.mark.parametrize("bad", [dict(r_pt_m=0.0), dict(gastroc_share=1.5), dict(cocontraction=-0.1),
                                 dict(hamstring_rule="minimal"), dict(pcsa_vasti_m2=0.0)])
def test_bad_parameters_are_user_errors(bad):
    with pytest.raises(UnloaderError):
        CompressionConfig(**bad)


def fake_dynamics(names, columns):
    n = len(next(iter(columns.values())))
    return SimpleNamespace(
        time=np.arange(n) * 0.01, force_names=names, force=lambda name: np.asarray(columns[name], float),
        f_knee_tibia=np.column_stack([np.zeros(n), np.full(n, -700.0), np.zeros(n)]),
        kfm=np.zeros(n), kam=np.full(n, 10.0),
    )


@pytest.mark.parametrize("side,hip,ankle", [("r", "hip_flexion_r_moment", "ankle_angle_r_moment"),
                                             ("l", "hip_flex_l_moment", "ankle_flex_l_moment"),
                                             ("l", "hip_flexion_l_moment", "ankle_angle_l_moment")])
def test_leg_moment_columns_for_each_model_family_and_side(side, hip, ankle):
    other = "r" if side == "l" else "l"
    names = [hip, ankle, hip.replace(f"_{side}_", f"_{other}_"), ankle.replace(f"_{side}_", f"_{other}_")]
    dyn = fake_dynamics(names, {hip: [0.0], ankle: [-100.0], names[2]: [99.0], names[3]: [99.0]})
    assert leg_moments(dyn, side)["columns"] == (hip, ankle)
    forces, source = compression_from_dynamics(dyn, side)
    assert float(forces.gastrocnemius[0]) == pytest.approx(700.0)  # the braced side's ankle, not the other
    assert float(forces.intersegmental[0]) == pytest.approx(700.0) and ankle in source


def test_missing_ankle_column_is_a_user_error():
    dyn = fake_dynamics(["hip_flexion_r_moment"], {"hip_flexion_r_moment": [0.0]})
    with pytest.raises(UnloaderError, match="ankle"):
        compression_from_dynamics(dyn, "r")


def test_trial_without_joint_reaction_uses_the_estimate():
    names = ["hip_flexion_r_moment", "ankle_angle_r_moment"]
    dyn = fake_dynamics(names, {names[0]: [0.0, 0.0], names[1]: [-100.0, 0.0]})
    loads = knee_loads_from_trial(SimpleNamespace(joint_reaction=None), dynamics=dyn)
    np.testing.assert_allclose(loads.F_axial, [700.0 + 700.0 + 14.0 / 0.045, 700.0])
    assert loads.sources["F_axial"].startswith("muscle-group estimate") and loads.sources["M_add"].startswith("RNEA")
    legacy = knee_loads_from_trial(SimpleNamespace(joint_reaction=None), dynamics=dyn, cfg=ContactConfig(estimate="single_muscle"))
    np.testing.assert_allclose(legacy.F_axial, [700.0, 700.0])


# --------------------------------------------------------------------------- frontal plane


def _dynamics(side: str, hip_add: bool = True):
    """A stance-like record: knee extensor then flexor moment, hip extensor then flexor, push-off, abductors."""
    s = np.linspace(0.0, 1.0, 61)
    columns = {
        f"hip_flexion_{side}_moment": 60.0 * np.sin(2 * np.pi * s) * -1.0,
        f"ankle_angle_{side}_moment": -110.0 * np.sin(np.pi * s) ** 4,
    }
    if hip_add:
        columns[f"hip_adduction_{side}_moment"] = -70.0 * np.sin(np.pi * s)
    dyn = fake_dynamics(list(columns), columns)
    dyn.kfm = 40.0 * np.sin(2 * np.pi * s)
    dyn.kam = 35.0 * np.sin(np.pi * s)
    return dyn


def test_iliotibial_band_from_the_hip_abductors_loads_the_lateral_condyle():
    """Single support: internal hip abductor moment 80 N·m → ITB 0.178·80/0.040 = 356 N, 30 mm
    lateral. With the condyles 30 mm either side and no external moment, moment balance about the
    medial contact point puts its whole pull on the lateral condyle (closed form: MCF = 0)."""
    from pipeline.contact import frontal_balance

    f = muscle_group_forces(0.0, 0.0, 0.0, 0.0, M_hip_add=-80.0)
    assert float(f.iliotibial_band) == pytest.approx(0.178 * 80.0 / 0.040)
    assert float(f.F_axial) == pytest.approx(float(f.iliotibial_band))
    assert float(f.frontal_moment) == pytest.approx(-0.030 * float(f.iliotibial_band))
    b = frontal_balance(f.F_axial, 0.0 + f.frontal_moment, 0.030, 0.030)
    assert float(b.medial) == pytest.approx(0.0, abs=1e-9) and float(b.lateral) == pytest.approx(float(f.F_axial))
    assert float(muscle_group_forces(0.0, 0.0, 0.0, 0.0, M_hip_add=+50.0).iliotibial_band) == 0.0  # adductor moment


@pytest.mark.parametrize(
    "moments, group, place",
    [
        ((40.0, 0.0, 0.0), "vasti", -0.005),  # extensor moment: the quadriceps through the patellar tendon
        ((0.0, 0.0, -100.0), "gastrocnemius", 0.685 * 0.0245 - 0.315 * 0.027),  # plantarflexion, knee balanced by vasti
        ((-30.0, 0.0, 0.0), "knee_flexors", 0.0034),
    ],
)
def test_each_groups_frontal_moment_is_its_force_at_its_place(moments, group, place):
    """Σ F y over the groups, y the Gait2392 places (+ medial): one group at a time in closed form."""
    m_ke, m_hf, m_ad = moments
    f = muscle_group_forces(0.0, m_ke, m_hf, m_ad)
    others = {"vasti": -0.005, "knee_flexors": 0.0034}
    expected = getattr(f, group) * place + sum(getattr(f, g) * y for g, y in others.items() if g != group)
    assert float(f.frontal_moment) == pytest.approx(float(expected))
    assert float(getattr(f, group)) > 0


def test_frontal_moment_reaches_the_condyles_and_balances_every_frame():
    """knee_loads_from_trial adds the groups' moment to the net adduction moment (the default), and the
    contact stage's balance MCF r_MA − LCF r_LA + tissue moment = M_add = KAM + M_muscle holds per frame."""
    from pipeline.contact import contact_stage

    dyn = _dynamics("r")
    with_m = knee_loads_from_trial(time=dyn.time, dynamics=dyn, side="r")
    without = knee_loads_from_trial(time=dyn.time, dynamics=dyn, side="r", cfg=ContactConfig(muscle_frontal_moment=False))
    forces, _ = compression_from_dynamics(dyn, "r")
    np.testing.assert_allclose(with_m.M_add, dyn.kam + forces.frontal_moment)
    np.testing.assert_allclose(without.M_add, dyn.kam)
    np.testing.assert_allclose(with_m.M_muscle, forces.frontal_moment)
    c = contact_stage(with_m.time, with_m.F_axial, with_m.M_add, M_muscle=with_m.M_muscle)
    np.testing.assert_allclose(c.MCF * c.r_MA - c.LCF * c.r_LA + c.tissue_moment, dyn.kam + forces.frontal_moment, atol=1e-9)
    np.testing.assert_allclose(c.M_muscle, forces.frontal_moment)


def test_a_planar_model_gets_no_iliotibial_band():
    dyn = _dynamics("r", hip_add=False)
    forces, source = compression_from_dynamics(dyn, "r")
    assert np.all(forces.iliotibial_band == 0) and "no iliotibial band" in source
