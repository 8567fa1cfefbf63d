"""Checks before a run starts: output paths, output size, plausibility of the bodies (issue 10).

Everything here runs before any integration and turns an OS-level problem into a
:class:`fidelity.config.ConfigError` (exit code 2) with a message naming the option:

* :func:`check_output_dir` — ``--out`` must be a directory that can be created and written (not a
  file, not under a file, not in a read-only or virtual file system such as ``/proc``); probed by
  creating and removing a temporary entry, so nothing is left behind.
* :func:`check_file_target` — ``--mcap``, ``--rrd``, ``--junit``: not a directory, its directory
  exists and is writable; :func:`check_distinct` — ``--mcap`` and ``--rrd`` are different files.
* :func:`estimate_output` / :func:`check_output_size` — samples and bytes of the time series from
  the run length and the cadence (arithmetic, no allocation), refused above a limit:
  ``--max-output-gb`` or the environment variable ``FIDELITY_MAX_OUTPUT_GB`` (default
  :data:`DEFAULT_MAX_OUTPUT_GB`). A warning when the output directory's file system has less free
  space than the run needs (parts + the consolidated file).
* :func:`implausible` — sizes and masses that are almost certainly a unit mistake (a mesh in km),
  reported as :class:`PlausibilityWarning` (the run goes on: the harness cannot know the intent).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
import shutil
import tempfile
import warnings
from pathlib import Path

from fidelity.config import ConfigError, Scenario
from fidelity.output import COLUMNS as _OUTPUT_COLUMNS

__all__ = [
    "DEFAULT_MAX_OUTPUT_GB",
    "BYTES_PER_SAMPLE",
    "PlausibilityWarning",
    "check_output_dir",
    "check_file_target",
    "check_distinct",
    "estimate_output",
    "max_output_bytes",
    "output_limit",
    "check_output_size",
    "implausible",
    "warn_implausible",
]

#: Default limit on the time-series size [GB = 1e9 bytes]. The paper's longest runs (200 yr at the
#: 600-s cadence, 10.5 M samples) make 3.6 GB; 8 GB leaves room for finer cadences of such runs
#: while refusing a typo (cadence 0.001 s for half a year: 5.4 TB) before it exhausts memory or disk.
DEFAULT_MAX_OUTPUT_GB = 8.0
#: Bytes per output sample: one float64 per column of the catalogue (fidelity.output.COLUMNS, 43
#: with the built-in effects' power columns; an effect registered from outside adds one more, which
#: this estimate leaves out: a few per cent).
BYTES_PER_SAMPLE = len(_OUTPUT_COLUMNS) * 8
ENV_MAX_OUTPUT = "FIDELITY_MAX_OUTPUT_GB"


class PlausibilityWarning(UserWarning):
    """An input that is valid but almost certainly a unit mistake."""


# --------------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------------


def _first_existing(p: Path) -> Path:
    q = p
    while True:
        try:
            if q.exists() or q == q.parent:
                return q
        except OSError:
            return q
        q = q.parent


def _probe_dir(d: Path, flag: str, target: Path) -> None:
    """Create and remove a temporary directory in ``d`` (proves it is writable)."""
    try:
        tmp = tempfile.mkdtemp(prefix=".fidelity-probe-", dir=d)
        os.rmdir(tmp)
    except OSError as exc:
        raise ConfigError(flag, f"cannot write to '{d}' (needed for '{target}'): "
                          f"{exc.strerror or exc}") from None


def check_output_dir(path: str | os.PathLike, flag: str = "out") -> None:
    """``path`` is (or can be created as) a writable directory; else a ConfigError naming ``flag``."""
    p = Path(path).expanduser().absolute()
    anc = _first_existing(p)
    if anc == p:
        if not p.is_dir():
            raise ConfigError(flag, f"'{path}' exists and is not a directory")
        _probe_dir(p, flag, p)
        return
    if not anc.is_dir():
        raise ConfigError(flag, f"cannot create '{path}': '{anc}' is a file, not a directory")
    _probe_dir(anc, flag, p)


def check_file_target(path: str | os.PathLike, flag: str, example: str = "run.out") -> None:
    """``path`` can be written as a file: not a directory, its directory exists and is writable."""
    p = Path(path).expanduser().absolute()
    if p.is_dir():
        raise ConfigError(flag, f"'{path}' is a directory; give a file name such as '{Path(path) / example}'")
    parent = p.parent
    if not parent.is_dir():
        anc = _first_existing(parent)
        why = "is a file" if anc.exists() and not anc.is_dir() else "does not exist"
        raise ConfigError(flag, f"directory of '{path}' {why} ('{anc if why == 'is a file' else parent}')")
    _probe_dir(parent, flag, p)


def check_distinct(paths: dict) -> None:
    """Different options must name different files (``{"mcap": p1, "rrd": p2}``; None entries skipped)."""
    seen: dict[str, str] = {}
    for flag, path in paths.items():
        if path is None:
            continue
        real = os.path.realpath(os.path.expanduser(str(path)))
        for f2, r2 in seen.items():
            same = real == r2 or (os.path.exists(real) and os.path.exists(r2) and os.path.samefile(real, r2))
            if same:
                raise ConfigError(flag, f"--{flag} and --{f2} name the same file '{path}'; the second "
                                  "recording would overwrite the first: give two different files")
        seen[flag] = real


# --------------------------------------------------------------------------------------------
# Output size
# --------------------------------------------------------------------------------------------


def estimate_output(scenario: Scenario) -> tuple[int, int]:
    """(samples, bytes) of the run's time series, from run length and cadence (no allocation).

    Samples = floor(T / cadence) + 1 (+1 if T is off the grid; fidelity.run.sample_times); bytes =
    samples x :data:`BYTES_PER_SAMPLE` (uncompressed: an upper bound of the compressed Parquet files).
    On disk the run holds it up to twice (parts and timeseries.parquet); in memory the driver holds
    at most one part (fidelity.run.PART_ROWS samples), whatever the run length.
    """
    T, dt = scenario.run.duration_s, scenario.run.output_cadence_s
    if T is None:
        return 0, 0
    n = math.floor(T / dt * (1.0 + 1e-12)) + 2
    return n, n * BYTES_PER_SAMPLE


_LIMIT_GB: contextvars.ContextVar = contextvars.ContextVar("max_output_gb", default=None)


@contextlib.contextmanager
def output_limit(gb: float | None):
    """Within this block the output-size limit is ``gb`` gigabytes (``--max-output-gb``); None: unchanged."""
    if gb is None:
        yield
        return
    if not (isinstance(gb, (int, float)) and math.isfinite(gb) and gb > 0):
        raise ConfigError("max-output-gb", f"must be a positive number, got {gb!r}")
    tok = _LIMIT_GB.set(float(gb))
    try:
        yield
    finally:
        _LIMIT_GB.reset(tok)


def max_output_bytes() -> float:
    """The output-size limit [bytes]: ``--max-output-gb`` (:func:`output_limit`), else the environment
    variable ``FIDELITY_MAX_OUTPUT_GB``, else :data:`DEFAULT_MAX_OUTPUT_GB`."""
    if _LIMIT_GB.get() is not None:
        return _LIMIT_GB.get() * 1e9
    raw = os.environ.get(ENV_MAX_OUTPUT)
    if raw is None or raw == "":
        return DEFAULT_MAX_OUTPUT_GB * 1e9
    try:
        gb = float(raw)
    except ValueError:
        raise ConfigError("max-output-gb", f"{ENV_MAX_OUTPUT} = {raw!r} is not a number") from None
    if not gb > 0:
        raise ConfigError("max-output-gb", f"must be > 0, got {raw!r}")
    return gb * 1e9


def check_output_size(scenario: Scenario, out_dir: str | os.PathLike | None = None) -> tuple[int, int]:
    """Refuse a run whose time series would exceed :func:`max_output_bytes`; warn when ``out_dir``'s
    file system lacks the space for it (parts + consolidated file). Returns (samples, bytes)."""
    n, nbytes = estimate_output(scenario)
    limit = max_output_bytes()
    if nbytes > limit:
        raise ConfigError("run.output_cadence_s", f"the run would produce {n:.4g} samples = {nbytes / 1e9:.4g} GB "
                          f"of time series (cadence {scenario.run.output_cadence_s:g} s over "
                          f"{scenario.run.duration_s:.6g} s), above the limit of {limit / 1e9:.4g} GB; choose a "
                          f"coarser run.output_cadence_s, or raise the limit with --max-output-gb "
                          f"(or {ENV_MAX_OUTPUT})")
    if out_dir is not None:
        anc = _first_existing(Path(out_dir).expanduser().absolute())
        try:
            free = shutil.disk_usage(anc).free
        except OSError:
            free = None
        if free is not None and 2 * nbytes > free:
            warnings.warn(f"the run needs about {2 * nbytes / 1e9:.3g} GB in '{out_dir}' (parts + timeseries.parquet) "
                          f"but only {free / 1e9:.3g} GB are free; if the disk fills the run stops with exit "
                          "code 3, the parts written so far stay valid and --resume continues after space is "
                          "freed", PlausibilityWarning, stacklevel=2)
    return n, nbytes


# --------------------------------------------------------------------------------------------
# Plausibility of the bodies
# --------------------------------------------------------------------------------------------

#: Radii outside this range [m] are flagged: the smallest known binary-asteroid secondaries are
#: ~10 m across (so 1 m is already far below), the largest asteroids ~500 km (1e6 m is far above).
#: A mesh in km gives ~0.1-1 "m", in mm ~1e5-1e6.
PLAUSIBLE_RADIUS_M = (1.0, 1.0e6)


def implausible(setup) -> list[str]:
    """Messages for sizes and masses that are almost certainly a unit mistake (empty if none)."""
    sy, sc = setup.system, setup.scenario
    msgs = []
    lo, hi = PLAUSIBLE_RADIUS_M
    for name, b, cfg in (("primary", sy.primary, sc.primary), ("secondary", sy.secondary, sc.secondary)):
        r = float(b.radius_eq)
        if not lo <= r <= hi:
            unit = ""
            if cfg.shape == "polyhedron":
                unit = (" (a mesh in km reads as metres: scale its vertices by 1000)" if r < lo else
                        " (a mesh in mm reads as metres: scale its vertices by 0.001)")
            msgs.append(f"{name}: volume-equivalent radius {r:.4g} m is outside the plausible range "
                        f"{lo:g} .. {hi:g} m for an asteroid{unit}")
    if sy.primary.mass < sy.secondary.mass:
        msgs.append(f"the primary ({sy.primary.mass:.4g} kg) is lighter than the secondary "
                    f"({sy.secondary.mass:.4g} kg): check the sizes and units of both bodies")
    return msgs


def warn_implausible(setup) -> list[str]:
    """Issue a :class:`PlausibilityWarning` for each :func:`implausible` message; return them."""
    msgs = implausible(setup)
    for m in msgs:
        warnings.warn(m, PlausibilityWarning, stacklevel=2)
    return msgs
