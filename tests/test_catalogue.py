"""One column catalogue (issue 12 point 3): mutual_potential.columns is the only source of column
names, units, frames and descriptions — the diagnostics kernel's order, the Parquet schema, the
recordings' metadata and the README tables (which must equal the generated ones)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fidelity import listing
from fidelity.output import COLUMN_DOCS, COLUMNS, _schema
from fidelity.record import COLUMN_INFO
from mutual_potential import columns as C
from mutual_potential.kernels.diagnostics import DIAG_COLUMNS

ROOT = Path(__file__).resolve().parent.parent
SUFFIX_UNITS = (("_m_s", "m/s"), ("_rad", "rad"), ("_J", "J"), ("_W", "W"), ("_m", "m"), ("_s", "s"))


def test_catalogue_order_is_time_then_the_diagnostics_kernel():
    names = C.column_names()
    assert names[0] == "t_s"
    assert tuple(c.name for c in C.catalogue() if c.source == "diagnostics") == DIAG_COLUMNS
    assert names == COLUMNS == tuple(COLUMN_DOCS) == tuple(COLUMN_INFO)
    assert len(set(names)) == len(names)


def test_a_catalogue_that_disagrees_with_the_kernel_is_refused():
    cols = list(C.catalogue())
    cols[1], cols[2] = cols[2], cols[1]
    with pytest.raises(RuntimeError, match="DIAG_COLUMNS"):
        C._check_diagnostics(cols)
    with pytest.raises(RuntimeError, match="DIAG_COLUMNS"):
        C._check_diagnostics(cols[:-1])


def test_units_match_name_suffixes_and_vectors_their_frames():
    for c in C.catalogue():
        for suf, unit in SUFFIX_UNITS:
            if c.name.endswith(suf):
                assert c.unit == unit, c
                break
    frames = {"H": "N", "r": "N", "v": "N", "wA_": "A", "wB_": "B", "qA_": "A", "qB_": "B"}
    for pre, fr in frames.items():
        comps = [c for c in C.catalogue() if c.name.startswith(pre) and c.name[len(pre):len(pre) + 1] in "wxyz"
                 and c.source == "diagnostics"]
        assert comps and all(c.frame == fr for c in comps), (pre, comps)


def test_output_and_recordings_take_their_metadata_from_the_catalogue():
    schema = _schema()
    for c in C.catalogue():
        md = schema.field(c.name).metadata
        assert md[b"unit"].decode() == c.unit and md[b"description"].decode() == c.description
        info = COLUMN_INFO[c.name]
        assert (info.unit, info.description, info.rerun_path) == (c.unit, c.description, c.series)


@pytest.mark.parametrize("name", sorted(listing.TABLES))
def test_readme_tables_are_the_generated_ones(name):
    blocks = listing.readme_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert name in blocks, f"README.md has no '<!-- generated: {name} -->' block"
    assert blocks[name] == listing.TABLES[name](), (
        f"README table '{name}' is stale: python -m fidelity.listing --write README.md")


def test_listing_check_detects_a_stale_table(tmp_path):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    p = tmp_path / "R.md"
    p.write_text(text.replace("| `t_s` | s |", "| `t_s` | ms |"), encoding="utf-8")
    assert listing.main(["--check", str(p)]) == 1
    assert listing.main(["--write", str(p)]) == 0
    assert p.read_text(encoding="utf-8") == text and listing.main(["--check", str(p)]) == 0


def test_an_extension_contributes_columns_everywhere():
    """extend_catalogue (the hook for an effect's columns, e.g. power_tides_W) reaches the output
    schema and the recordings; names are unique and a late registration is an error (fresh
    interpreter: the catalogue of this process is frozen)."""
    code = """
from mutual_potential.columns import Column, extend_catalogue, catalogue
extend_catalogue([Column("power_test_W", "W", "-", "test power", series="power/test", source="test")])
try:
    extend_catalogue([Column("power_test_W", "W", "-", "again", source="test")])
    raise SystemExit("duplicate accepted")
except ValueError:
    pass
from fidelity.output import COLUMNS, COLUMN_DOCS
from fidelity.record import COLUMN_INFO
assert COLUMNS[-1] == "power_test_W" and COLUMN_DOCS["power_test_W"] == ("W", "test power")
assert COLUMN_INFO["power_test_W"].rerun_path == "power/test"
try:
    extend_catalogue([Column("late_W", "W", "-", "late", source="test")])
    raise SystemExit("late registration accepted")
except RuntimeError:
    pass
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_bad_entries_are_refused():
    with pytest.raises(ValueError):
        C.Column("x y", "m", "N", "bad name")
    with pytest.raises(ValueError):
        C.Column("x_m", "m", "Q", "bad frame")
    with pytest.raises(ValueError):
        C.Column("x_m", "m", "N", " ")


def test_columns_are_what_the_models_produce():
    """Every catalogue column but t_s is produced by a model's diagnostics (no documented column that
    no code writes)."""
    from mutual_potential import bodies, models
    from mutual_potential.state import pack_state

    s = models.SystemSpec(6.674e-11, bodies.sphere(390.0, 2200.0), bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, 2200.0))
    m = models.build_model("simple", s)
    y = pack_state([1200.0, 0, 0], [0, 0.17, 0], [1, 0, 0, 0], [0, 0, 7.7e-4], [1, 0, 0, 0], [0, 0, 1.4e-4])
    d = m.diagnostics([0.0], y)
    assert set(d) == set(C.column_names())
    assert all(np.isfinite(v).all() for v in d.values())
