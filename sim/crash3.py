"""Crush energy of a measured crush profile, CRASH3 (docs/evidence.md, "Crush energy").

The linear force-crush model of CRASH3 (CRASH3 user's guide, DOT HS 805 732): the force
per unit width is ``A + B c`` at a crush depth ``c``, with stiffness coefficients ``A``
[N/m] and ``B`` [N/m2] from barrier tests, and ``G = A^2 / (2 B)`` [N] the energy per
unit width absorbed before any permanent crush.  Over a damage width ``w`` measured at
six equally spaced depths ``c1 .. c6`` (five intervals of ``w / 5``, trapezoidal rule):

    E = (w/5) [A/2 (c1 + 2c2 + 2c3 + 2c4 + 2c5 + c6)
               + B/6 (c1^2 + 2c2^2 + 2c3^2 + 2c4^2 + 2c5^2 + c6^2
                      + c1c2 + c2c3 + c3c4 + c4c5 + c5c6)
               + 5 A^2 / (2B)]

The force-direction correction ``(1 + tan^2 alpha)`` is not applied: the scenario
gives the energy of the profile as measured.
"""

from __future__ import annotations

from collections.abc import Sequence

DEPTHS = 6  # [-] CRASH3's six equally spaced crush measurements


def crash3_energy(width: float, depths: Sequence[float], a: float, b: float) -> float:
    """[J] energy absorbed by the crush profile ``depths`` [m] over ``width`` [m].

    ``a`` [N/m] and ``b`` [N/m2] are the CRASH3 stiffness coefficients per unit width.

    A uniform 0.1 m over 1 m is ``w (A c + B c^2 / 2 + G)`` = 3000 + 1500 + 1500 J:

    >>> round(crash3_energy(1.0, [0.1] * 6, 30000.0, 300000.0), 6)
    6000.0
    """
    if len(depths) != DEPTHS:
        raise ValueError(f"CRASH3 takes {DEPTHS} crush depths, got {len(depths)}")
    c1, c2, c3, c4, c5, c6 = (float(c) for c in depths)
    linear = c1 + 2 * c2 + 2 * c3 + 2 * c4 + 2 * c5 + c6
    square = (c1 * c1 + 2 * c2 * c2 + 2 * c3 * c3 + 2 * c4 * c4 + 2 * c5 * c5 + c6 * c6
              + c1 * c2 + c2 * c3 + c3 * c4 + c4 * c5 + c5 * c6)
    return (width / 5.0) * (a / 2.0 * linear + b / 6.0 * square + 5.0 * a * a / (2.0 * b))
