"""The default Rerun blueprint."""

from __future__ import annotations

from typing import Sequence

from .columns import _check_model


def rerun_blueprint(models: Sequence[str] = ("simple", "hifi")):
    """The default Rerun blueprint: Euler angles, energies, and the 3-D scene.

    Top row: one time-series view per 1-2-3 Euler angle, each with every model's series and
    the difference. Bottom row: tabs with one view per energy (all models; SI joules), a view
    of the energy differences, and a 3-D view of ``/world`` with both bodies of every model.
    """
    import rerun.blueprint as rrb

    models = [_check_model(m) for m in models]
    euler = [
        rrb.TimeSeriesView(name=f"{ang} [rad]", origin="/",
                           contents=[f"/{m}/euler/{ang}" for m in models] + [f"/diff/euler/{ang}"])
        for ang in ("roll", "pitch", "yaw")
    ]
    energy = [
        rrb.TimeSeriesView(name=f"E {kind} [J]", origin="/",
                           contents=[f"/{m}/energy/{kind}" for m in models])
        for kind in ("free", "total", "secondary", "orbit", "excess")
    ]
    energy.append(rrb.TimeSeriesView(name="energy differences [J]", origin="/diff/energy"))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(*euler, name="1-2-3 Euler angles (secondary vs synchronous frame)"),
            rrb.Horizontal(rrb.Tabs(*energy, name="energies"),
                           rrb.Spatial3DView(name="bodies (N frame, m)", origin="/world"),
                           column_shares=[3, 2]),
        ),
        collapse_panels=False,
    )
