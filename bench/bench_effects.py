"""Cost of the effect chain (mutual_potential/effects): ns per right-hand-side evaluation of each
model form with the built-in effects (cached, inlined chain) and with one more effect registered from
outside the package but switched off (the uncached closures of effects/chain.py), and the time to
compile that closure right-hand side (the generic DOP853 driver it then needs compiles on first
integration, tens of seconds more; not timed here).

Run:  PYTHONPATH=.:tests python bench/bench_effects.py [--repeats 5]

The extra effect is the test-only spin drag (tests/_extra_effect.py). Each timing is the median
(min in brackets) of --repeats CPU-time measurements of a compiled loop of rhs calls on the
didymos-post-dart initial state (process_time, so that other processes on the machine count less).
"""
import argparse
import statistics
import time

import numpy as np
from numba import njit

from fidelity.config import load_scenario
from fidelity.setup import build_setup
from mutual_potential import effects

FORMS = (("simple", {}), ("simple", {"options.formulation": "secondary-frame"}), ("hifi", {}))


@njit
def _loop(rhs, y, args, out, n):
    s = 0.0
    for _ in range(n):
        y[0] += 1e-9
        rhs(0.0, y, args, out)
        s += out[3]
    return s


def _time(model, overrides, repeats):
    setup, m = build_setup(load_scenario("didymos-post-dart").with_overrides(overrides), model)
    form = m.internal
    rhs = form.rhs if form is not None else m.rhs
    y = form.to_internal(setup.y0) if form is not None else setup.y0.copy()
    out = np.empty(y.size)
    n = 1_000_000 if model == "simple" else 50_000
    t0 = time.perf_counter()
    _loop(rhs, y.copy(), m.args, out, 2)
    compile_s = time.perf_counter() - t0
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        _loop(rhs, y.copy(), m.args, out, n)
        ts.append((time.process_time() - t0) / n * 1e9)
    return statistics.median(ts), min(ts), compile_s, m.effects.builtin


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    from _extra_effect import EFFECT

    rows = []
    for model, ov in FORMS:
        base = _time(model, ov, a.repeats)
        effects.register_effect(EFFECT)
        try:
            extra = _time(model, ov, a.repeats)
        finally:
            effects.unregister_effect(EFFECT.name)
        rows.append((model + (" " + ov["options.formulation"] if ov else ""), base, extra))
    print(f"{'form':28s} {'built-in ns/rhs':>20s} {'+1 extra (off) ns/rhs':>24s} {'ratio':>6s} {'rhs compile s':>14s}")
    for name, b, e in rows:
        assert b[3] and not e[3]
        print(f"{name:28s} {b[0]:9.1f} [{b[1]:7.1f}] {e[0]:12.1f} [{e[1]:7.1f}] {e[0] / b[0]:6.2f} {e[2]:14.1f}")


if __name__ == "__main__":
    main()
