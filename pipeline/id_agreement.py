"""How a user's own inverse-dynamics file (``--inverse-dynamics``) agrees with the run's RNEA.

A lab that gives its OpenSim ID output wants to know whether the run saw the same joint
moments: a different filter, another model or GRF applied to the wrong body shows up here
first. Each column the file shares with the run (OpenSim's ``<coordinate>_moment`` /
``<coordinate>_force`` names) is compared over the time both cover, the file interpolated
linearly onto the run's frames:

    RMS difference  d_j = sqrt(mean_t (τ_run,j(t) − τ_file,j(t))²)     (N·m or N)
    relative        d_j / max_t |τ_file,j(t)|

Example
-------
>>> import numpy as np
>>> from pipeline.trial import Table
>>> t = np.linspace(0.0, 1.0, 11)
>>> yours = Table(time=t, columns=["knee_angle_r_moment"], data=np.sin(t)[:, None], in_degrees=False)
>>> a = id_agreement(yours, t, ["knee_angle_r_moment", "hip_flexion_r_moment"], np.c_[np.sin(t) + 0.01, t])
>>> a.columns, round(float(a.rms_difference[0]), 6)
(['knee_angle_r_moment'], 0.01)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.params import quantity

MIN_COMMON_FRAMES = 3  # fewer frames in common say nothing about agreement


@dataclass(frozen=True)
class IdAgreement:
    """Per shared column: the RMS difference between the run's generalized forces and the file's."""

    columns: list[str] = quantity("", "OpenSim ID column names compared")
    rms_difference: np.ndarray = quantity("N·m or N", "RMS of run − file over the common frames, per column")
    peak: np.ndarray = quantity("N·m or N", "max |file| over the common frames, per column")
    start_time: float = quantity("s", "first common frame")
    end_time: float = quantity("s", "last common frame")

    @property
    def relative(self) -> np.ndarray:
        """RMS difference / the file's peak, per column (0 where the file's column is all zero)."""
        return np.divide(self.rms_difference, self.peak, out=np.zeros_like(self.rms_difference), where=self.peak > 0)

    def of(self, column: str) -> tuple[float, float] | None:
        """(RMS difference, relative) of ``column``, or None when it was not compared."""
        if column not in self.columns:
            return None
        j = self.columns.index(column)
        return float(self.rms_difference[j]), float(self.relative[j])


def id_agreement(reference, time, force_names, generalized_forces) -> IdAgreement | None:
    """Compare the run's generalized forces (``time`` (N,), ``force_names``, (N, C) array) with
    ``reference`` (a :class:`pipeline.trial.Table` read from the user's ID ``.sto``).

    None when the two share no column or fewer than :data:`MIN_COMMON_FRAMES` frames in time.
    """
    time = np.asarray(time, dtype=float)
    ref_time = np.asarray(reference.time, dtype=float)
    common = [name for name in force_names if name in reference.columns]
    inside = (time >= ref_time.min()) & (time <= ref_time.max()) if ref_time.size else np.zeros(time.shape, bool)
    if not common or int(inside.sum()) < MIN_COMMON_FRAMES:
        return None
    ours = np.asarray(generalized_forces, dtype=float)[inside][:, [list(force_names).index(c) for c in common]]
    theirs = np.column_stack([np.interp(time[inside], ref_time, reference.column(c)) for c in common])
    return IdAgreement(
        columns=common,
        rms_difference=np.sqrt(np.mean((ours - theirs) ** 2, axis=0)),
        peak=np.max(np.abs(theirs), axis=0),
        start_time=float(time[inside][0]),
        end_time=float(time[inside][-1]),
    )
