"""A test-only effect defined outside the package (tests/test_effect_extension.py; DESIGN.md
"Adding an effect"): linear spin drag on the primary,

    Gamma_A = -c wA   [N m],   P = dE/dt = Gamma_A . wA = -c |wA|^2   [W],

with c [N m s] >= 0: a drag of the primary's spin by an external medium (no reaction on the orbit
or the secondary), so it removes energy and changes the total angular momentum by exactly
dH/dt = Gamma_A. Written in vectors only, so it is frame-covariant (the kernel protocol's common
frame C may be N or B). For an isotropic primary with nothing else acting on it the spin decays as
wA(t) = wA(0) exp(-c t / I_A).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mutual_potential.effects import Effect
from mutual_potential.errors import SpecError

SD_C = 0      # drag coefficient c [N m s]
SD_ON = 1     # 1.0 enabled


@dataclass(frozen=True)
class SpinDragSpec:
    """enabled: bool; c: drag coefficient [N m s], finite and >= 0."""

    enabled: bool = False
    c: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.c) and self.c >= 0.0):
            raise SpecError(f"spin_drag.c must be finite and >= 0, got {self.c!r}", "spin_drag.c")


def pack(spec: SpinDragSpec, system) -> np.ndarray:
    p = np.zeros(2)
    p[SD_C] = spec.c
    p[SD_ON] = 1.0 if spec.enabled else 0.0
    return p


@njit(cache=True, inline="always")
def spin_drag_kernel(ep, o, rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, wbbx, wbby, wbbz, RB,
                     IB1, IB2, IB3, m):
    """kernels/effect_chain.py protocol: torque -c wA on A (frame C), power -c |wA|^2."""
    if ep[o + SD_ON] == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    c = ep[o + SD_C]
    return (-c * wax, -c * way, -c * waz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            -c * (wax * wax + way * way + waz * waz))


EFFECT = Effect(name="spin_drag", spec=SpinDragSpec, pack=pack, n_params=2, kernel=spin_drag_kernel,
                conservative=False, power_column="power_spin_drag_W",
                power_description="spin drag of the primary, -c |wA|^2 (test-only effect)")
