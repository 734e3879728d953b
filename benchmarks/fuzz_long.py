"""A long run of the scenario-loader fuzzing of tests/test_fuzz.py, with the outcome counts.

The same three strategies as the CI test (document mutations, ``--set`` overrides, byte
mutations of the file), each for ``--examples`` examples (default 20,000 in all), randomised
unless ``--seed`` is given. Every example must load into a scenario that runs for 0.05 s or
raise ``ScenarioError``; the first other exception stops the run with hypothesis's shrunk
example. An example that runs longer than ``RUN_BUDGET`` (a hang) is counted and shown, not
raised. Prints, per strategy, how many examples were rejected, ran (by status) or hung.

Run: python benchmarks/fuzz_long.py [--examples 20000] [--seed N]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import test_fuzz as fuzz
from hypothesis import HealthCheck, given, seed, settings

HANGS: list[Any] = []
"""Examples that took longer than ``test_fuzz.RUN_BUDGET`` (a solver that never finishes)."""


def _returning_none(body: Callable[[Any], str]) -> Callable[[Any], None]:
    """``body`` as a hypothesis test (which must return None); a hang is counted, not raised."""
    def test(case: Any) -> None:
        try:
            body(case)
        except fuzz.Budget:
            fuzz.COUNTS["hang"] += 1
            HANGS.append(case)

    return test


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=20_000, help="examples in all (split over 3 strategies)")
    parser.add_argument("--seed", type=int, default=None, help="hypothesis seed (default: random)")
    args = parser.parse_args()
    per = max(args.examples // 3, 1)
    cfg = settings(max_examples=per, deadline=None, database=None,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                          HealthCheck.filter_too_much])
    tests = {"document": (fuzz.document_mutation(), fuzz.check_document),
             "override": (fuzz.override_mutation(), fuzz.check_override),
             "bytes": (fuzz.byte_mutation(), fuzz.check_bytes)}
    warnings.simplefilter("ignore")
    totals: Counter[str] = Counter()
    t0 = time.perf_counter()
    for name, (strategy, body) in tests.items():
        fuzz.COUNTS.clear()
        t1 = time.perf_counter()
        test = cfg(given(strategy)(_returning_none(body)))
        if args.seed is not None:
            test = seed(args.seed)(test)
        test()
        counts = dict(sorted(fuzz.COUNTS.items()))
        totals.update(fuzz.COUNTS)
        print(f"{name:9} {sum(counts.values()):6d} examples in {time.perf_counter() - t1:6.1f} s: {counts}", flush=True)
    print(f"{'all':9} {sum(totals.values()):6d} examples in {time.perf_counter() - t0:6.1f} s: "
          f"{dict(sorted(totals.items()))}; no exception other than ScenarioError")
    for case in HANGS[:5]:
        print(f"hang (> {fuzz.RUN_BUDGET:g} s): {case!r}")


if __name__ == "__main__":
    main()
