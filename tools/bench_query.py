"""Benchmark of the catalog query language on a full-size catalog.

Builds an 11,131-trial catalog (1,009 robot trials and 10,122 simulated sequences, variables
drawn with a seeded RNG from the vocabularies and validated as TrialMeta), then times
``Catalog.query`` (compile included) for a few representative expressions against a plain
Python list comprehension over the row dicts, run in the same process.

Usage::

    python tools/bench_query.py [--runs 200] [--seed 0]

Exits 1 if the median of the main query is 10 ms or more, 2 if any query disagrees with its
list-comprehension baseline.
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

from uwlpd.meta.trial import parse_trial_meta
from uwlpd.meta.vocab import ROBOT_VOCABULARY, SIM_VOCABULARY
from uwlpd.store.catalog import Catalog, Row, flatten_meta
from uwlpd.store.query import parse

ROBOT_TRIALS = 1_009
SIM_TRIALS = 10_122
MAIN_LIMIT_MS = 10.0

Predicate = Callable[[Row], bool]


def _number(value: object) -> float:
    """A row value as a number, NaN (false in every ordering) where it is not one."""
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


MAIN = 'source == "mug" and fill >= 60 and motion != "high"'
MIX = (
    'domain == "sim" and (camera_height == "low" or camera_distance == "far")'
    " and not liquid_rendered == false"
)

QUERIES: list[tuple[str, str, Predicate]] = [
    ("main", MAIN,
     lambda r: r.get("source") == "mug" and _number(r.get("fill")) >= 60 and r.get("motion") != "high"),
    ("membership", 'target in ["bowl", "pan", "fruit_bowl"]',
     lambda r: r.get("target") in ("bowl", "pan", "fruit_bowl")),
    ("boolean mix", MIX,
     lambda r: r.get("domain") == "sim" and r.get("liquid_rendered") is not False
     and (r.get("camera_height") == "low" or r.get("camera_distance") == "far")),
    ("float range", "reflectivity > 0.5 and index_of_refraction <= 1.4",
     lambda r: _number(r.get("reflectivity")) > 0.5 and _number(r.get("index_of_refraction")) <= 1.4),
    ("id lookup", 'trial_id == "sim-05000"', lambda r: r.get("trial_id") == "sim-05000"),
    ("nulls", "target_ml != null and target_ml >= 100", lambda r: _number(r.get("target_ml")) >= 100),
    ("not in", "activity_video not in [1, 2, 3]", lambda r: r.get("activity_video") not in (1, 2, 3)),
    ("dotted", 'quality.frames >= 150 and collection in ["prior", "new"]',
     lambda r: _number(r.get("quality.frames")) >= 150 and r.get("collection") in ("prior", "new")),
]


def _common(trial_id: str, rng: random.Random) -> dict[str, Any]:
    return {
        "trial_id": trial_id,
        "provenance": {"uwlpd_version": "0.1.0", "created": "2026-01-01T00:00:00Z"},
        "quality": {"frames": rng.randrange(60, 300), "valid_fraction": rng.uniform(0.6, 1.0),
                    "onset_frame": rng.choice([None, rng.randrange(5, 50)])},
    }


def robot_trial(index: int, rng: random.Random) -> dict[str, Any]:
    """TrialMeta (as JSON) of one robot trial with randomly chosen variables."""
    variables: dict[str, Any] = {name: rng.choice(values) for name, values in ROBOT_VOCABULARY.items()}
    if variables["collection"] == "prior":
        variables["target_ml"] = float(rng.randrange(0, 300))
        variables["initial_ml"] = float(rng.randrange(100, 400))
    return {**_common(f"robot-{index:04d}", rng), "domain": "robot", "calibration_id": f"calib-{index % 7}",
            "description": f"robot trial {index}", "near_m": rng.choice([None, 0.4]), "variables": variables}


def sim_trial(index: int, rng: random.Random) -> dict[str, Any]:
    """TrialMeta (as JSON) of one simulated sequence with randomly chosen variables."""
    variables: dict[str, Any] = {name: rng.choice(values) for name, values in SIM_VOCABULARY.items()}
    variables.update(
        scene=rng.randrange(0, 100), target_texture=rng.randint(1, 7), source_texture=rng.randint(1, 7),
        activity_video=rng.choice([None, *range(1, 9)]), reflectivity=rng.random(),
        index_of_refraction=rng.uniform(1.0, 1.6), liquid_rendered=rng.random() > 0.1,
    )
    return {**_common(f"sim-{index:05d}", rng), "domain": "sim", "variables": variables}


def build_rows(seed: int) -> list[Row]:
    """All 11,131 catalog rows, validated as TrialMeta and flattened."""
    rng = random.Random(seed)
    metas = [robot_trial(i, rng) for i in range(ROBOT_TRIALS)]
    metas += [sim_trial(i, rng) for i in range(SIM_TRIALS)]
    return [flatten_meta(parse_trial_meta(m)) for m in metas]


def _time_ms(fn: Callable[[], object], runs: int) -> list[float]:
    times = []
    for _ in range(runs):
        start = time.perf_counter_ns()
        fn()
        times.append((time.perf_counter_ns() - start) / 1e6)
    return times


def _p95(times: list[float]) -> float:
    return statistics.quantiles(times, n=20)[-1]


def bench_one(rows: list[Row], expression: str, predicate: Predicate, runs: int) -> dict[str, Any]:
    """Cold, warm and uncached-parse timings (ms) of one query and of its baseline."""
    catalog = Catalog(rows)
    parse.cache_clear()
    cold = _time_ms(lambda: catalog.query(expression), 1)[0]
    warm = _time_ms(lambda: catalog.query(expression), runs)

    def uncached() -> object:
        parse.cache_clear()
        return catalog.query(expression)

    fresh = _time_ms(uncached, runs)
    baseline = _time_ms(lambda: [r["trial_id"] for r in rows if predicate(r)], runs)
    hits = catalog.query(expression)
    agrees = hits == [r["trial_id"] for r in rows if predicate(r)]
    return {"hits": len(hits), "cold": cold, "median": statistics.median(warm), "p95": _p95(warm),
            "fresh": statistics.median(fresh), "baseline": statistics.median(baseline), "agrees": agrees}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--runs", type=int, default=200, help="timed runs per query (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed of the generated catalog")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = build_rows(args.seed)
    n_fields = len(Catalog(rows).fields)
    print(f"catalog: {len(rows):,} rows ({ROBOT_TRIALS:,} robot + {SIM_TRIALS:,} sim), {n_fields} fields, "
          f"built in {time.perf_counter() - start:.1f} s")
    print(f"{args.runs} runs per query; times in ms, compile included; python {sys.version.split()[0]}")
    columns = ("cold", "median", "p95", "no-cache", "baseline")
    header = f"{'query':<12} {'hits':>6} " + " ".join(f"{c:>9}" for c in columns) + f" {'ratio':>7}"
    print(header)
    print("-" * len(header))
    status = 0
    results = {}
    for name, expression, predicate in QUERIES:
        r = results[name] = bench_one(rows, expression, predicate, args.runs)
        print(f"{name:<12} {r['hits']:>6} {r['cold']:>9.3f} {r['median']:>9.3f} {r['p95']:>9.3f} "
              f"{r['fresh']:>9.3f} {r['baseline']:>9.3f} {r['baseline'] / r['median']:>6.1f}x"
              + ("" if r["agrees"] else "  MISMATCH"))
        status = status or (0 if r["agrees"] else 2)
    print("ratio = baseline median / median; no-cache = median with the parse cache cleared before each run")
    main_ms = results["main"]["median"]
    if main_ms >= MAIN_LIMIT_MS:
        print(f"FAIL: main query median {main_ms:.3f} ms >= {MAIN_LIMIT_MS} ms")
        return 1
    print(f"OK: main query median {main_ms:.3f} ms < {MAIN_LIMIT_MS} ms")
    return status


if __name__ == "__main__":
    sys.exit(main())
