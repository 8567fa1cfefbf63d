"""The ``fidelity`` command line (console script ``fidelity = fidelity.cli:main``).

Subcommands:

* ``fidelity run <scenario|file.toml> [--model M] [--years Y | --days D] [--out DIR] [--set k=v ...]
  [--order N] [--quiet]`` and ``fidelity run --resume DIR`` — integrate a scenario (see README);
* ``fidelity scenarios`` — list the built-in scenarios;
* further subcommands (``check``, ``compare``, ``study``) are contributed through the entry-point
  group ``fidelity.commands``: each entry point is a function ``register(subparsers)`` that adds
  its parser and sets ``func=handler(args) -> int``. Missing or broken contributors are skipped
  (``FIDELITY_DEBUG=1`` prints why).

Exit codes: 0 success, 2 bad input (a one-line message naming the field, no traceback),
3 integration failure (all samples produced so far are kept), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from fidelity import __version__
from fidelity.config import ConfigError, builtin_scenarios, load_scenario, parse_override
from fidelity.units import DEG, YEAR_S

__all__ = ["main", "build_parser"]

ENTRY_POINT_GROUP = "fidelity.commands"
#: In-tree contributors tried in addition to installed entry points (running from a source tree).
_IN_TREE = (("fidelity.checks.cli", "register"), ("fidelity.reference", "register"),
            ("fidelity.listing", "register"))


def add_scenario_options(p, default_length: str = "the scenario's run.years/run.days") -> None:
    """The options that change the scenario, read by :func:`_scenario_from_args` (``fidelity run``,
    ``fidelity compare``): ``--years`` | ``--days``, ``--order``, ``--set`` (repeatable)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--years", type=float, help=f"run length in Julian years (default {default_length})")
    g.add_argument("--days", type=float, help=f"run length in days (default {default_length})")
    p.add_argument("--order", type=int, help="expansion order of the hifi model (overrides hifi.order)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scenario field; VALUE is a TOML literal (repeatable)")


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="integrate a scenario and write timeseries.parquet + summary.json",
                       description="Integrate a built-in scenario or a TOML file with a registered model.")
    p.add_argument("scenario", nargs="?", help="built-in name (see 'fidelity scenarios') or path to a .toml file")
    p.add_argument("--model", default="simple", help="registered model: simple (sphere-ellipsoid) or hifi "
                   "(see 'fidelity models')")
    add_scenario_options(p)
    p.add_argument("--out", help="output directory (must not already hold a run)")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run stored in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no printed summary")
    p.add_argument("--mcap", metavar="FILE", help="also record the run as MCAP (Foxglove), streamed per chunk")
    p.add_argument("--rrd", metavar="FILE", help="also record the run as a Rerun recording (.rrd), streamed per chunk")
    p.add_argument("--repair", action="store_true",
                   help="with --resume: rewind the run to its last verified part (bad parts and everything "
                        "after them are moved to DIR/discarded/), then continue")
    p.add_argument("--max-output-gb", type=float, metavar="GB",
                   help="refuse runs whose time series would exceed GB gigabytes (default 8; also "
                        "FIDELITY_MAX_OUTPUT_GB)")
    add_recording_options(p)
    p.set_defaults(func=_cmd_run)


def add_recording_options(p) -> None:
    """Options of the --mcap/--rrd recordings (shared with ``fidelity compare``; fidelity/record/plan.py)."""
    p.add_argument("--mcap-compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="MCAP chunk compression (default zstd)")
    p.add_argument("--full-rate-days", default="10", metavar="D|FIRST,LAST|all",
                   help="record every sample of the first and last D days (default 10), FIRST,LAST days, or 'all'; "
                        "the whole run is recorded as an envelope (min/max per run.envelope_window_s)")
    p.add_argument("--epoch", default=None, metavar="ISO-TIME",
                   help="calendar time of t = 0 for the MCAP time axis (default: the scenario's run.epoch, else "
                        "2022-09-26T23:14:24Z, the DART impact; 'unix' for 1970-01-01)")


def recording_plan(args, scenario):
    """The RecordingPlan of the --mcap/--rrd options (bad values are ConfigErrors naming the option)."""
    from fidelity.envelope import DEFAULT_ENVELOPE_WINDOW_S
    from fidelity.record import RecordError, RecordingPlan, parse_epoch, parse_full_rate_days

    try:
        days = parse_full_rate_days(args.full_rate_days)
    except RecordError as exc:
        raise ConfigError("full-rate-days", str(exc)) from None
    try:
        # default: the scenario's calendar time of t = 0 (run.epoch) when it has one, else DEFAULT_EPOCH
        epoch = parse_epoch(args.epoch if args.epoch is not None else scenario.run.epoch)
    except RecordError as exc:
        raise ConfigError("epoch", str(exc)) from None
    window = getattr(scenario.run, "envelope_window_s", None) or DEFAULT_ENVELOPE_WINDOW_S
    return RecordingPlan.for_run(scenario.run.duration_s, window, days, epoch)


def _add_scenarios(sub) -> None:
    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)


def _contributors():
    """(name, register) pairs from in-tree modules and the ``fidelity.commands`` entry points."""
    import importlib
    from importlib import metadata

    found = []
    for mod, attr in _IN_TREE:
        try:
            found.append((mod, getattr(importlib.import_module(mod), attr)))
        except Exception as exc:  # noqa: BLE001 - optional contributor
            _debug(f"skipping {mod}:{attr}: {exc}")
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception as exc:  # noqa: BLE001
        _debug(f"entry points unavailable: {exc}")
        eps = []
    for ep in eps:
        try:
            found.append((ep.name, ep.load()))
        except Exception as exc:  # noqa: BLE001 - missing package or attribute: ignore gracefully
            _debug(f"skipping entry point {ep.name} ({ep.value}): {exc}")
    return found


def _debug(msg: str) -> None:
    if os.environ.get("FIDELITY_DEBUG"):
        print(f"fidelity: {msg}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with the built-in and all contributed subcommands."""
    parser = argparse.ArgumentParser(prog="fidelity", description="Binary-asteroid dissipation harness "
                                     "(Meyer et al. 2023 validation).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_run(sub)
    _add_scenarios(sub)
    seen = set(sub.choices)
    for name, register in _contributors():
        before = set(sub.choices)
        try:
            register(sub)
        except argparse.ArgumentError as exc:  # duplicate command name: keep the first
            _debug(f"contributor {name} not registered: {exc}")
        except Exception as exc:  # noqa: BLE001
            _debug(f"contributor {name} failed to register: {exc}")
        seen |= set(sub.choices) - before
    return parser


def _cmd_scenarios(args) -> int:
    items = builtin_scenarios()
    width = max(len(n) for n in items) if items else 0
    for name, desc in items.items():
        print(f"{name:<{width}}  {desc}")
    return 0


def _scenario_from_args(args):
    if not args.scenario:
        raise ConfigError("scenario", "give a scenario name or file (or --resume DIR)")
    scenario = load_scenario(args.scenario)
    overrides = dict(parse_override(item) for item in args.overrides)
    if args.years is not None:
        overrides["run.years"] = args.years
    if args.days is not None:
        overrides["run.days"] = args.days
    if args.order is not None:
        overrides["hifi.order"] = args.order
    return scenario.with_overrides(overrides) if overrides else scenario


def _print_summary(res) -> None:
    from fidelity.setup import describe_primary_shape

    s = res.summary
    c, f, r = s["conservation"], s.get("final", {}), s["run"]
    lines = [
        f"status        : {res.status} ({res.message})",
        f"model         : {s['model']}   scenario: {s['scenario']['name']}",
        f"simulated     : {f.get('t_end_s', 0.0) / YEAR_S:.6g} yr of {r['duration_s'] / YEAR_S:.6g} yr, "
        f"{r['n_samples']} samples",
        f"primary shape : {describe_primary_shape(s)}",
        f"wall time     : {r['wall_time_s']:.1f} s   steps: {s['counters']['naccept']} accepted, "
        f"{s['counters']['nreject']} rejected",
    ]
    if c.get("max_rel_energy_error") is not None:
        tag = " (includes dissipation)" if c["dissipation_on"] else ""
        lines.append(f"max |dE/E0|   : {c['max_rel_energy_error']:.3e}{tag}"
                     f"   (over |E_free|: {c['max_energy_error_over_free']:.3e})")
        hh = c.get("max_H_error_over_orbital")
        lines.append(f"max |dH|/|H0| : {c['max_rel_H_error']:.3e}"
                     + (f"   (over |H_orb|: {hh:.3e})" if hh is not None else ""))
    if "tidal_bookkeeping" in c:
        tb = c["tidal_bookkeeping"]
        lines.append(f"tidal work    : {tb['tidal_work_J']:.6g} J vs energy change {tb['energy_change_J']:.6g} J")
    if f:
        lines.append(f"final         : a = {f['a_m']:.6f} m, e = {f['e']:.6f}, "
                     f"libration amplitude = {f['libration_amplitude_rad'] / DEG:.4f} deg "
                     f"(max over the last {f['libration_window_s'] / YEAR_S:.3g} yr)")
    if s["run"].get("epoch_utc"):
        lines.append(f"calendar      : {s['run']['epoch_utc']} (t = 0) to {s['run']['end_utc']} (UTC)")
    if res.out_dir is not None:
        files = [s["files"][k] for k in ("timeseries", "envelope", "summary") if s["files"].get(k)]
        lines.append(f"files         : {files[0]}")
        lines += [f"                {f}" for f in files[1:]]

    print("\n".join(lines))


def _preflight_run(args):
    """Every check of the run's options that needs no model, before any file is created (issue 10):
    --order only with hifi; --out, --mcap, --rrd writable, distinct, not directories; output size."""
    from fidelity import preflight

    if args.repair and not args.resume:
        raise ConfigError("repair", "--repair works with --resume DIR only")
    if args.resume:
        return None
    from fidelity.setup import model_info
    from mutual_potential.models import available_models

    if args.order is not None and not model_info(args.model).expansion_orders:
        have = [n for n in available_models() if model_info(n).expansion_orders]
        raise ConfigError("order", f"--order sets the expansion order of a model that has one "
                          f"({', '.join(have)}); the '{args.model}' model has none (use --model "
                          f"{have[0]}, or drop --order)")
    if args.out is not None:
        preflight.check_output_dir(args.out)
    for flag, path, example in (("mcap", args.mcap, "run.mcap"), ("rrd", args.rrd, "run.rrd")):
        if path is not None:
            preflight.check_file_target(path, flag, example)
    preflight.check_distinct({"mcap": args.mcap, "rrd": args.rrd})
    scenario = _scenario_from_args(args)
    preflight.check_output_size(scenario, args.out)
    return scenario


def _cmd_run(args) -> int:
    from fidelity.run import ProgressBar, resume_run, run_scenario

    if args.resume:
        if args.scenario or args.overrides or args.years or args.days or args.order or args.out:
            raise ConfigError("resume", "--resume DIR takes no scenario, --set, --years/--days, --order or --out")
        if args.mcap or args.rrd:
            raise ConfigError("resume", "--mcap/--rrd record a run from its start; they cannot be used with --resume")
    scenario = _preflight_run(args)  # [integrity] before any file or recorder is created
    progress = None if args.quiet else ProgressBar()
    if args.resume:
        res = resume_run(args.resume, progress=progress, repair=args.repair)
    elif args.mcap or args.rrd:
        from fidelity.record import open_recording

        meta = {"kind": "fidelity run", "scenario": scenario.name, "model": args.model,
                "fingerprint": scenario.fingerprint(), "source": scenario.source,
                "duration_s": scenario.run.duration_s}
        for flag, path in (("mcap", args.mcap), ("rrd", args.rrd)):
            if path is not None and not Path(path).parent.is_dir():
                raise ConfigError(flag, f"directory of '{path}' does not exist")
        plan = recording_plan(args, scenario)
        # protobuf state: bit-exact and ~2x cheaper than JSON (bench/bench_record.py)
        with open_recording(mcap=args.mcap, rrd=args.rrd, models=(args.model,), plan=plan, metadata=meta,
                            compression=None if args.mcap_compression == "none" else args.mcap_compression,
                            recording_name=f"run {scenario.name} {args.model} "
                                           f"{scenario.run.duration_s / YEAR_S:.3g} yr") as rec:
            res = run_scenario(scenario, model=args.model, out_dir=args.out, progress=progress, recorder=rec)
    else:
        res = run_scenario(scenario, model=args.model, out_dir=args.out, progress=progress)
    if progress is not None:
        progress.close()
    if not args.quiet:
        _print_summary(res)
        if getattr(args, "mcap", None):
            print(f"recording     : {args.mcap}  (Foxglove: open the file, import the layout "
                  f"{Path(args.mcap).with_suffix('.foxglove.json')})")
        if getattr(args, "rrd", None):
            print(f"                {args.rrd}  (rerun {args.rrd})")
    if res.status == "failed":
        print(f"fidelity: integration failed: {res.message}; samples kept"
              + (f" in {res.out_dir}" if res.out_dir else ""), file=sys.stderr)
    return res.exit_code


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 2 bad input, 3 integration failure, 130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    import warnings

    from fidelity import signals
    from fidelity.preflight import PlausibilityWarning, output_limit

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, PlausibilityWarning):
            print(f"fidelity: warning: {message}", file=sys.stderr)
        else:
            orig_show(message, category, filename, lineno, file, line)

    try:
        # SIGTERM/SIGHUP take the Ctrl-C path; --max-output-gb applies to this command only
        with signals.handled(), warnings.catch_warnings(), output_limit(getattr(args, "max_output_gb", None)):
            orig_show = warnings.showwarning
            warnings.simplefilter("always", PlausibilityWarning)
            warnings.showwarning = show                      # one plain line per plausibility warning
            return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"fidelity: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"fidelity: {_interrupt_message(args, exc)}", file=sys.stderr)
        return 130
    except OSError as exc:
        code, msg = _os_error_message(args, exc)
        print(f"fidelity: error: {msg}", file=sys.stderr)
        return code


def _run_dir(args) -> Path | None:
    if getattr(args, "command", None) != "run":
        return None
    d = getattr(args, "resume", None) or getattr(args, "out", None)
    return Path(d) if d else None


def _interrupt_message(args, exc) -> str:
    """What an interrupt left behind, stated truthfully (issue 10)."""
    from fidelity import integrity

    what = f"interrupted ({exc})" if str(exc) else "interrupted (SIGINT)"
    if getattr(args, "command", None) != "run":
        return what
    d = _run_dir(args)
    if d is None:
        return f"{what}; no --out was given, so nothing was kept"
    if not (d / "run.json").is_file():
        return f"{what} before the run started; nothing to resume in {d}"
    try:
        n = integrity.parts_expected(d)
        k = len(integrity.manifest(d, n))    # manifest entries only: no part file is read here
    except ConfigError:
        n = k = None
    if not n:
        return (f"{what} before the first chunk was written: no samples and no checkpoint yet; "
                f"'fidelity run --resume {d}' starts the run again from t = 0")
    return (f"{what}; {k} part(s) with the samples of {n} chunk(s) and the checkpoint are kept in {d}; "
            f"continue with 'fidelity run --resume {d}'")


def _os_error_message(args, exc: OSError) -> tuple[int, str]:
    """Exit code and message of an OS error (disk full, permissions, ...) during a command."""
    import errno

    from fidelity import integrity

    where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
    base = f"{exc.strerror or exc}{where}"
    full = exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))
    d = _run_dir(args)
    if d is None:
        return 2, base
    if not (d / "run.json").is_file():
        return 2, f"{base}; the run did not start"
    try:
        n = integrity.parts_expected(d)
        k = len(integrity.verify_parts(d, n))
        state = (f"the {k} part(s) written so far ({n} chunk(s)) and the checkpoint are valid (verified)" if n else
                 "no part was written yet")
    except ConfigError as err:
        state = f"verification after the error: {err}"
    fix = "free disk space" if full else "fix the cause"
    return 3, (f"{'disk full' if full else 'OS error'} while writing the run: {base}; {state}; "
               f"{fix} and continue with 'fidelity run --resume {d}'")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
