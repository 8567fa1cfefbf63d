"""fidelity.io_util: atomic writes keep the old file (or none) on failure and leave no temporary
file behind; the output-directory guard refuses what would overwrite results; the progress line
throttles to one line per interval off a TTY."""

import io
import json

import numpy as np
import pytest

from fidelity.config import ConfigError
from fidelity.io_util import (ProgressLine, atomic_path, atomic_write_json, atomic_write_text,
                              ensure_new_output_dir)


def _leftovers(d):
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


def test_atomic_write_replaces_and_cleans_up(tmp_path):
    p = tmp_path / "sub" / "a.json"
    atomic_write_json(p, {"x": np.float64(1.5), "v": np.arange(3), "n": np.int64(2)})
    assert json.loads(p.read_text()) == {"x": 1.5, "v": [0, 1, 2], "n": 2}
    assert p.read_text().endswith("\n")
    atomic_write_text(p, "second")
    assert p.read_text() == "second" and _leftovers(p.parent) == []


def test_atomic_path_keeps_old_file_on_error(tmp_path):
    p = tmp_path / "b.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_text("half-written")
            raise RuntimeError("killed")
    assert p.read_text() == "old" and _leftovers(tmp_path) == []
    with pytest.raises(TypeError):            # not JSON-serialisable: nothing written
        atomic_write_json(tmp_path / "c.json", {"f": object()})
    assert not (tmp_path / "c.json").exists() and _leftovers(tmp_path) == []


def test_output_dir_guard(tmp_path):
    files = ("report.json", "report.md")
    assert ensure_new_output_dir(tmp_path / "new", files) == tmp_path / "new"   # absent: fine
    ensure_new_output_dir(tmp_path, files)                                     # empty: fine
    (tmp_path / "other.txt").write_text("x")
    ensure_new_output_dir(tmp_path, files)                                     # unrelated files: fine
    (tmp_path / "report.md.partial").write_text("x")                           # an interrupted write
    with pytest.raises(ConfigError, match=r"already holds a comparison \(report.md\); choose another"):
        ensure_new_output_dir(tmp_path, files, what="a comparison", hint="choose another --out")
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ConfigError, match="exists and is not a directory"):
        ensure_new_output_dir(f, files)


def test_progress_line_throttles_off_a_tty():
    buf = io.StringIO()                       # not a TTY: new lines, at most one per interval
    bar = ProgressLine(buf, interval=3600.0)
    assert bar.show("first") and not bar.show("second")
    assert bar.show("forced", force=True)
    bar.message("note")
    bar.end()
    assert buf.getvalue() == "first\nforced\nnote\n"
    off = io.StringIO()
    quiet = ProgressLine(off, enabled=False)
    assert not quiet.show("x", force=True)
    quiet.message("y")
    assert off.getvalue() == ""


def test_progress_line_redraws_in_place_on_a_tty():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    buf = Tty()
    bar = ProgressLine(buf, interval=0.0)
    bar.show("long line")
    bar.show("short")
    bar.message("warn")
    assert buf.getvalue() == "\rlong line" + "\rshort    " + "\nwarn\n"
