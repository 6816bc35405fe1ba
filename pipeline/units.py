"""Physical constants shared by every stage (SI)."""

STANDARD_GRAVITY = 9.80665  # m/s², ISO 80000-3 standard gravity; the shipped .osim models use it too


def body_weight(mass_kg: float) -> float:
    """Body weight in N of a subject of ``mass_kg`` kg under standard gravity.

    Example
    -------
    >>> round(body_weight(72.6), 2)
    711.96
    """
    return mass_kg * STANDARD_GRAVITY
