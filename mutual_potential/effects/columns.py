"""The built-in effects' power columns in the output catalogue (mutual_potential/columns.py imports
this module, listed in its PROVIDERS, before it freezes the catalogue).

One column per effect: its power dE/dt [W] at each sample, from the effect's compiled kernel
(Model.diagnostics -> Model.effect_power). Effects registered later with
:func:`mutual_potential.effects.register_effect` add their column to Model.diagnostics only (the
catalogue, hence the output files, is fixed once read).
"""
from ..columns import Column, extend_catalogue
from . import BUILTIN_EFFECTS

extend_catalogue([Column(e.power_column, "W", "-", e.power_description, series=f"power/{e.name}", source=e.name)
                  for e in BUILTIN_EFFECTS])
