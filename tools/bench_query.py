"""Benchmark of the catalog query language on a full-size catalog.

Builds an 11,131-trial catalog (1,009 robot trials and 10,122 simulated sequences, variables
drawn with a seeded RNG from the vocabularies and validated as TrialMeta), then times
``Catalog.query`` (compile included) for a few representative expressions against a plain
Python list comprehension over the row dicts, run in the same process.

Then the frame queries at the paper's scale: a frame table of 5,008,950 frames (the 10,122
simulated sequences of 450 frames, 4,554,900 frames, and the 1,009 robot trials of 450 frames)
generated in memory over the same catalog, timed through ``FrameTable.query`` (compile, the
mask and the selected rows) against a hand-written numpy filter of the same columns.

Usage::

    python tools/bench_query.py [--runs 200] [--frame-runs 30] [--seed 0]

Exits 1 if the median of the main query is 10 ms or more or that of the main frame query 50 ms
or more, 2 if any query disagrees with its baseline.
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

import numpy as np

from uwlpd.meta.trial import parse_trial_meta
from uwlpd.meta.vocab import ROBOT_VOCABULARY, SIM_VOCABULARY
from uwlpd.store.catalog import Catalog, Row, flatten_meta
from uwlpd.store.frame_table import FrameTable
from uwlpd.store.query import parse

ROBOT_TRIALS = 1_009
SIM_TRIALS = 10_122
MAIN_LIMIT_MS = 10.0
FRAMES_PER_TRIAL = 450
FRAME_LIMIT_MS = 50.0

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
    """The 95th percentile (with one run, that run)."""
    return statistics.quantiles(times, n=20)[-1] if len(times) > 1 else times[0]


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


FrameBaseline = Callable[[dict[str, np.ndarray], Callable[[Predicate], np.ndarray]], np.ndarray]

FRAME_QUERIES: list[tuple[str, str, FrameBaseline]] = [
    ("main", 'liquid_px > 1000 and source == "mug"',
     lambda c, per_trial: (c["liquid_px"] > 1000) & per_trial(lambda r: r.get("source") == "mug")),
    ("frame only", "onset == true and dropped_before == false and liquid_px >= 500",
     lambda c, per_trial: (c["onset"] != 0) & (c["dropped_before"] == 0) & (c["liquid_px"] >= 500)),
    ("robot sync", 'domain == "robot" and thermal_residual_ns < 5000000 and valid_px >= 250000',
     lambda c, per_trial: per_trial(lambda r: r.get("domain") == "robot") & (c["thermal_residual_ns"] >= 0)
     & (c["thermal_residual_ns"] < 5_000_000) & (c["valid_px"] >= 250_000)),
    ("either", 'frame < 10 or (fill == 90 and liquid_px > 20000)',
     lambda c, per_trial: (c["frame"] < 10) | (per_trial(lambda r: r.get("fill") == 90) & (c["liquid_px"] > 20000))),
    ("nulls", "valid_px == null and frame in [0, 100, 200]",
     lambda c, per_trial: (c["valid_px"] == -1) & np.isin(c["frame"], [0, 100, 200])),
]


def build_frame_columns(n_trials: int, seed: int) -> dict[str, np.ndarray]:
    """The frame index columns of ``n_trials`` trials of 450 frames (robot trials first, then sim):
    liquid from a per-trial onset on, pixel counts, sync residuals (robot only), ~1 % dropped frames."""
    rng = np.random.default_rng(seed)
    n = n_trials * FRAMES_PER_TRIAL
    frame = np.tile(np.arange(FRAMES_PER_TRIAL, dtype=np.int64), n_trials)
    robot = np.arange(n) < ROBOT_TRIALS * FRAMES_PER_TRIAL
    onset = np.repeat(rng.integers(20, 200, n_trials), FRAMES_PER_TRIAL)
    wet = frame >= onset
    step = np.where(rng.random(n) < 0.01, 66_666_666, 33_333_333)
    dropped = step > 33_333_333
    residual = rng.integers(0, 16_000_000, (2, n))
    return {
        "frame": frame, "time_ns": 1_700_000_000_000_000_000 + np.cumsum(step),
        "liquid_px": np.where(wet, rng.integers(0, 40_000, n), 0),
        "valid_px": np.where(robot, rng.integers(200_000, 307_200, n), -1),
        "onset": wet.astype(np.int64),
        "depth_residual_ns": np.where(robot, residual[0], -1), "thermal_residual_ns": np.where(robot, residual[1], -1),
        "dropped_before": dropped.astype(np.int64), "dropped_after": np.roll(dropped, -1).astype(np.int64),
    }


def bench_frames(rows: list[Row], runs: int, seed: int) -> dict[str, dict[str, Any]]:
    """Cold and warm timings (ms) of each frame query and of its numpy baseline."""
    start = time.perf_counter()
    columns = build_frame_columns(len(rows), seed)
    catalog = Catalog(rows)
    table = FrameTable(catalog, [FRAMES_PER_TRIAL] * len(rows), columns)
    print(f"\nframe table: {len(table):,} frames ({SIM_TRIALS:,} x {FRAMES_PER_TRIAL} sim + {ROBOT_TRIALS:,} x "
          f"{FRAMES_PER_TRIAL} robot), built in {time.perf_counter() - start:.1f} s")
    counts = np.full(len(rows), FRAMES_PER_TRIAL)

    def per_trial(predicate: Predicate) -> np.ndarray:
        return np.repeat(np.array([predicate(r) for r in rows], dtype=bool), counts)

    results = {}
    for name, expression, baseline in FRAME_QUERIES:
        parse.cache_clear()
        cold = _time_ms(lambda e=expression: table.query(e), 1)[0]  # type: ignore[misc]
        warm = _time_ms(lambda e=expression: table.query(e), runs)  # type: ignore[misc]
        base = _time_ms(lambda b=baseline: np.flatnonzero(b(columns, per_trial)), runs)  # type: ignore[misc]
        hits = table.query(expression).rows
        results[name] = {"hits": len(hits), "cold": cold, "median": statistics.median(warm), "p95": _p95(warm),
                         "baseline": statistics.median(base),
                         "agrees": np.array_equal(hits, np.flatnonzero(baseline(columns, per_trial)))}
    return results


def _print_frames(results: dict[str, dict[str, Any]], runs: int) -> int:
    print(f"{runs} runs per frame query; times in ms, compile included; baseline: hand-written numpy filter "
          "(trial predicates in Python, spread with np.repeat)")
    header = f"{'frame query':<12} {'hits':>9} " + " ".join(f"{c:>9}" for c in ("cold", "median", "p95", "baseline"))
    print(header + f" {'ratio':>7}")
    print("-" * (len(header) + 8))
    status = 0
    for name, r in results.items():
        print(f"{name:<12} {r['hits']:>9} {r['cold']:>9.3f} {r['median']:>9.3f} {r['p95']:>9.3f} {r['baseline']:>9.3f} "
              f"{r['baseline'] / r['median']:>6.2f}x" + ("" if r["agrees"] else "  MISMATCH"))
        status = status or (0 if r["agrees"] else 2)
    return status


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--runs", type=int, default=200, help="timed runs per query (default 200)")
    parser.add_argument("--frame-runs", type=int, default=30, help="timed runs per frame query (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed of the generated catalog and frames")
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
    frames = bench_frames(rows, args.frame_runs, args.seed)
    status = status or _print_frames(frames, args.frame_runs)
    print("ratio = baseline median / median")
    failed = False
    for label, ms, limit in (("main query", results["main"]["median"], MAIN_LIMIT_MS),
                             ("main frame query", frames["main"]["median"], FRAME_LIMIT_MS)):
        over = ms >= limit
        failed = failed or over
        print(f"{'FAIL' if over else 'OK'}: {label} median {ms:.3f} ms {'>=' if over else '<'} {limit} ms")
    return 1 if failed else status


if __name__ == "__main__":
    sys.exit(main())
