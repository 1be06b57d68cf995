"""Learning works on CPU: an FCN (gray+flow) trained for a few minutes against the flow baseline.

Makes a small synthetic robot dataset (``uwlpd.synth`` robot trials, a calibration recording,
``uwlpd calibrate``, ``uwlpd ingest``), caches flow, trains an FCN on the trials whose target
container is one of the training targets, and evaluates it and the paper's baseline on held-out
trials whose targets (blue_bowl, tan_bowl, gold_mug, teal_mug) it never saw. Every step but the
trial generation is the ``uwlpd`` command a user would run; the commands are printed.

Run: ``.venv/bin/python tools/train_vs_baseline.py [--out DIR] [--steps 600] ...``
Results go to ``DIR/results.json`` and are printed as a table (docs/results.md has a run).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from uwlpd.meta.vocab import UNSEEN_TEST_TARGETS
from uwlpd.synth.robot import TRAINING_TARGETS, random_trial_params, write_robot_trial

TRAIN_FILLS = (90, 60, 30, 90, 60, 0, 90, 30, 60, 90, 30, 60)
TEST_FILLS = (90, 60, 30, 90, 60, 0, 30, 90)


def trial_plan(train: int, test: int, seed: int) -> list[tuple[int, str, int]]:
    """(index, target, fill) of each trial: training targets first, then the unseen ones."""
    plan = [(i, TRAINING_TARGETS[i % len(TRAINING_TARGETS)], TRAIN_FILLS[i % len(TRAIN_FILLS)])
            for i in range(train)]
    plan += [(train + j, UNSEEN_TEST_TARGETS[j % len(UNSEEN_TEST_TARGETS)], TEST_FILLS[j % len(TEST_FILLS)])
             for j in range(test)]
    return plan


def write_trial(raw: str, index: int, target: str, fill: int, seed: int, frames: int, scale: float) -> str:
    """One synthetic robot trial with the given target and fill (other variables drawn)."""
    params = random_trial_params(index, seed, frames=frames, scale=scale)
    variables = params.variables.model_copy(update={"target": target, "fill": fill})
    return str(write_robot_trial(Path(raw), params.model_copy(update={"variables": variables}), "mcap"))


def uwlpd(*args: str, log: list[str]) -> str:
    """Run one ``uwlpd`` command (printed and logged); its stdout."""
    command = ["uwlpd", *args]
    log.append(shlex.join(command))
    print("$", shlex.join(command), flush=True)
    done = subprocess.run([sys.executable, "-m", "uwlpd.cli", *args], check=True, capture_output=True,
                          text=True)
    print(done.stdout.rstrip(), flush=True)
    return done.stdout


def make_dataset(out: Path, args: argparse.Namespace, log: list[str]) -> dict[str, Any]:
    raw, plan = out / "raw", trial_plan(args.train_trials, args.test_trials, args.seed)
    with ProcessPoolExecutor(2) as pool:
        futures = [pool.submit(write_trial, str(raw), i, t, f, args.seed, args.frames, args.scale)
                   for i, t, f in plan]
        recordings = [f.result() for f in futures]
    uwlpd("synth", "calibration", str(out / "cal"), "--scale", str(args.scale), log=log)
    uwlpd("calibrate", str(out / "cal" / "synth-calib"), "-o", str(out / "calib.json"), log=log)
    uwlpd("ingest", *recordings, "--calibration", str(out / "calib.json"), "-o", str(out / "ds.zarr"),
          "--workers", "2", log=log)
    uwlpd("precompute", "flow", str(out / "ds.zarr"), "--size", args.size, log=log)
    return {"trials": [{"index": i, "target": t, "fill": f} for i, t, f in plan]}


def _targets(operator: str) -> str:
    """A query on the unseen test targets: ``target in [...]`` or ``target not in [...]``."""
    return f"target {operator} [" + ", ".join(f'"{t}"' for t in UNSEEN_TEST_TARGETS) + "]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="work directory (default: a temporary one)")
    parser.add_argument("--train-trials", type=int, default=8)
    parser.add_argument("--test-trials", type=int, default=4)
    parser.add_argument("--frames", type=int, default=60, help="frames per trial (30 Hz)")
    parser.add_argument("--scale", type=float, default=0.5, help="synth image scale (0.5 = 320x240)")
    parser.add_argument("--size", default="200x150", help="training and evaluation size WIDTHxHEIGHT")
    parser.add_argument("--crop", type=int, default=96, help="pre-training crop side, px")
    parser.add_argument("--pretrain-steps", type=int, default=200)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="uwlpd-results-"))
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    log: list[str] = []
    timings: dict[str, float] = {}
    start = time.perf_counter()
    data = make_dataset(out, args, log)
    timings["dataset_s"] = time.perf_counter() - start
    held_out, seen = _targets("in"), _targets("not in")
    t0 = time.perf_counter()
    uwlpd("train", str(out / "ds.zarr"), "--query", seen, "--model", "fcn", "--inputs", "gray+flow",
          "--fusion", "early", "--size", args.size, "--crop", str(args.crop), "--pretrain-steps",
          str(args.pretrain_steps), "--steps", str(args.steps), "--batch-size", str(args.batch_size),
          "--lr", str(args.lr), "--seed", str(args.seed), "--workers", "1", "--threads", "2",
          "--checkpoint-every", "200", "-o", str(out / "run"), log=log)
    timings["train_s"] = time.perf_counter() - t0
    results = {}
    evaluations = (("fcn", str(out / "run"), args.size), ("baseline", "baseline", args.size),
                   ("baseline@400x300", "baseline", "400x300"))
    for name, source, size in evaluations:
        t0 = time.perf_counter()
        uwlpd("evaluate", source, str(out / "ds.zarr"), "--query", held_out, "--size", size,
              "-o", str(out / "eval" / name), log=log)
        timings[f"evaluate_{name}_s"] = time.perf_counter() - t0
        results[name] = json.loads((out / "eval" / name / "auc.json").read_text())
    timings["total_s"] = time.perf_counter() - start
    report = {"args": {k: str(v) for k, v in vars(args).items()}, "commands": log, "timings_s": timings,
              **data, "results": results}
    (out / "results.json").write_text(json.dumps(report, indent=2) + "\n")
    print_table(results, timings, out)
    print_trials(results, data["trials"], args.train_trials)


def print_trials(results: dict[str, Any], plan: list[dict[str, Any]], train: int) -> None:
    """AUC of each held-out trial at slack 0 and 4, with its target and fill."""
    print(f"\n{'trial':<18}{'target':<11}{'fill':>5}" + "".join(f"{n + ' s0/s4':>24}" for n in results))
    for trial_id, info in zip(results["fcn"]["trials"], plan[train:], strict=True):
        cells = []
        for r in results.values():
            auc = r["trial_auc"][trial_id]
            cells.append(" / ".join("n/a" if auc[s] is None else f"{auc[s]:.3f}" for s in ("0", "4")))
        print(f"{trial_id:<18}{info['target']:<11}{info['fill']:>5}" + "".join(f"{c:>24}" for c in cells))


def print_table(results: dict[str, Any], timings: dict[str, float], out: Path) -> None:
    slacks = list(results["fcn"]["auc"])
    print(f"\nheld-out trials: {len(results['fcn']['trials'])}, frames: {results['fcn']['frames']}, "
          f"true liquid px: {results['fcn']['true_px']}")
    print(f"{'AUC':<18}{'size':>9}" + "".join(f"{'slack ' + s:>10}" for s in slacks))
    for name, r in results.items():
        size = "x".join(map(str, r["size"]))
        print(f"{name:<18}{size:>9}" + "".join(f"{r['auc'][s]:>10.4f}" for s in slacks))
    print("wall time: " + ", ".join(f"{k} {v:.0f}" for k, v in timings.items()))
    print(f"results: {out / 'results.json'}")


if __name__ == "__main__":
    main()
