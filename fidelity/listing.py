"""Listings generated from the declarations: registered models (mutual_potential.models.ModelInfo),
integration methods (mutual_potential.integrate.METHODS) and output columns (mutual_potential.columns).

The README's tables of the three are these listings verbatim, between the markers
``<!-- generated: NAME -->`` and ``<!-- end generated: NAME -->`` (tests/test_catalogue.py checks that
they are equal, so the README cannot drift from the code)::

    fidelity models                          # models and integration methods, plain text
    fidelity columns                         # output columns, plain text
    python -m fidelity.listing --check README.md   # exit 1 and name the stale tables
    python -m fidelity.listing --write README.md   # rewrite the generated tables in place
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

__all__ = ["TABLES", "models_markdown", "methods_markdown", "columns_markdown", "readme_blocks",
           "update_readme", "register", "main"]


def _yes(b: bool) -> str:
    return "yes" if b else "no"


def _esc(s: str) -> str:
    return str(s).replace("|", "\\|")


def _table(head, rows) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(_esc(c) for c in r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def _infos():
    from mutual_potential import models

    return [models.model_info(n) for n in models.available_models()]


def models_markdown() -> str:
    """Markdown table of the registered models and their declared capabilities."""
    from mutual_potential.integrate import METHODS

    rows = []
    for i in _infos():
        orders = f"{i.expansion_orders[0]}..{i.expansion_orders[-1]}" if i.expansion_orders else "— (degree 2)"
        forms = ", ".join(f"`{f}`" + (" (events)" if f in i.event_formulations else "")
                          for f in i.formulations) or "— (common state)"
        meths = ", ".join(f"`{m}`" + (" (conservative only)" if METHODS[m].conservative_only else "")
                          for m in i.methods)
        rows.append((f"`{i.name}`", i.summary, _yes(i.uses_primary_figure), meths, forms, orders))
    return _table(("model", "what it is", "sees the primary's figure", "integrators",
                   "`options.formulation`", "`hifi.order`"), rows)


def methods_markdown() -> str:
    """Markdown table of the integration methods (``integrator.method``)."""
    from mutual_potential.integrate import METHODS

    infos = _infos()
    rows = []
    for m in METHODS.values():
        users = ", ".join(f"`{i.name}`" for i in infos if m.name in i.methods)
        rows.append((f"`{m.name}`", m.summary, m.engine, "adaptive" if m.adaptive else "fixed",
                     _yes(m.dense_output), _yes(m.exact_chunking), _yes(m.conservative_only),
                     _yes(m.tide_events), users))
    return _table(("`integrator.method`", "scheme", "engine", "step", "dense output", "exact chunking",
                   "conservative only", "tide events", "models"), rows)


def columns_markdown() -> str:
    """Markdown table of the output columns (mutual_potential.columns)."""
    from mutual_potential.columns import markdown_table

    return markdown_table()


#: README table name -> generator.
TABLES = {"models": models_markdown, "methods": methods_markdown, "columns": columns_markdown}

_BLOCK = re.compile(r"<!-- generated: (\w+) -->\n(.*?)<!-- end generated: \1 -->", re.S)


def readme_blocks(text: str) -> dict[str, str]:
    """The generated blocks of a README text, by table name."""
    return {m.group(1): m.group(2) for m in _BLOCK.finditer(text)}


def update_readme(text: str) -> str:
    """``text`` with every generated block replaced by the current listing."""
    def sub(m):
        name = m.group(1)
        if name not in TABLES:
            raise KeyError(f"README block 'generated: {name}' names no listing (have {sorted(TABLES)})")
        return f"<!-- generated: {name} -->\n{TABLES[name]()}<!-- end generated: {name} -->"
    return _BLOCK.sub(sub, text)


def _text_listing(which: str) -> str:
    if which == "columns":
        from mutual_potential.columns import FRAMES, catalogue

        w = max(len(c.name) for c in catalogue())
        lines = [f"{c.name:<{w}}  {c.unit:<9} {c.frame}  {c.description}" for c in catalogue()]
        return "\n".join(lines + ["", "frames: " + ", ".join(f"{k} = {v}" for k, v in FRAMES.items())])
    from mutual_potential.integrate import METHODS

    lines = ["models:"]
    for i in _infos():
        lines.append(f"  {i.name:<8} {i.summary}")
        lines.append(f"           primary's figure: {_yes(i.uses_primary_figure)}; integrators: "
                     f"{', '.join(i.methods)}" + (f"; formulations: {', '.join(i.formulations)}"
                                                  if i.formulations else "")
                     + (f"; orders {i.expansion_orders[0]}..{i.expansion_orders[-1]}" if i.expansion_orders
                        else ""))
    lines.append("integrators (integrator.method):")
    lines += [f"  {m.name:<8} {m.summary}" for m in METHODS.values()]
    return "\n".join(lines)


def _cmd(args) -> int:
    if not args.markdown:
        print(_text_listing(args.listing))
    elif args.listing == "models":
        print(models_markdown() + "\n" + methods_markdown(), end="")
    else:
        print(columns_markdown(), end="")
    return 0


def register(subparsers) -> None:
    """Add ``models`` and ``columns`` to the ``fidelity`` command line (in-tree contributor)."""
    for name, help_ in (("models", "list the registered models, their capabilities and the integrators"),
                        ("columns", "list the output columns (name, unit, frame, meaning)")):
        p = subparsers.add_parser(name, help=help_)
        p.add_argument("--markdown", action="store_true", help="the README table(s) instead of plain text")
        p.set_defaults(func=_cmd, listing=name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fidelity.listing", description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--check", metavar="README", help="exit 1 if a generated table of README is stale")
    g.add_argument("--write", metavar="README", help="rewrite the generated tables of README in place")
    a = ap.parse_args(argv)
    path = Path(a.check or a.write)
    text = path.read_text(encoding="utf-8")
    new = update_readme(text)
    if a.check:
        stale = [k for k, v in readme_blocks(text).items() if readme_blocks(new)[k] != v]
        for k in stale:
            print(f"{path}: generated table '{k}' is stale (python -m fidelity.listing --write {path})",
                  file=sys.stderr)
        return 1 if stale else 0
    if new != text:
        from fidelity.io_util import atomic_write_text

        atomic_write_text(path, new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
