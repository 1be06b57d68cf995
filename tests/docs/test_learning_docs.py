"""docs/loaders.md, docs/models.md and docs/evaluation.md: the snippets on the demo dataset
(``ds.zarr`` in them is the demo's), with the few names a snippet leaves to the reader given
first, and the PR benchmark's output against a run of ``tools/bench_pr.py``."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.docs.markdown import exec_snippet, find, runs
from tests.docs.shell import python


@pytest.fixture
def ds_room(room: Callable[..., Path], demo_dataset: str) -> Path:
    """A room where ``ds.zarr`` is the demo's dataset (read only)."""
    where = room("learning")
    (where / "ds.zarr").symlink_to(demo_dataset)
    return where


@runs(("docs/loaders.md", "from torch.utils.data import DataLoader"))
def test_the_field_dataset_snippet_batches_physical_units(ds_room: Path) -> None:
    pytest.importorskip("torch")
    names: dict[str, object] = {}
    values = exec_snippet(find("docs/loaders.md", "from torch.utils.data import DataLoader").text,
                          "docs/loaders.md", names)
    (shape,) = values
    sample = names["sample"]
    assert isinstance(sample, dict) and isinstance(sample["trial"], str) and isinstance(sample["frame"], int)
    height, width = sample["color"].shape[:2]
    assert tuple(shape) == (8, height, width)  # type: ignore[arg-type]
    thermal = names["batch"]["thermal"]  # type: ignore[index]
    assert str(thermal.dtype) == "torch.float32" and 250 < float(thermal.mean()) < 350  # kelvin


@runs(("docs/loaders.md", "from uwlpd.loaders import Compose"))
def test_the_transform_snippet_gives_the_paper_s_inputs(ds_room: Path) -> None:
    pytest.importorskip("torch")
    names: dict[str, object] = {}
    exec_snippet(find("docs/loaders.md", "from uwlpd.loaders import Compose").text, "docs/loaders.md", names)
    sample = names["ds"][0]  # type: ignore[index]
    assert tuple(sample["input"].shape) == (4, 160, 160) and tuple(sample["label"].shape) == (160, 160)


@runs(("docs/models.md", "from uwlpd.models import build_model"))
def test_the_model_snippet_runs_an_lstm_fcn() -> None:
    torch = pytest.importorskip("torch")
    names: dict[str, object] = {"x": torch.rand(1, 3, 4, 48, 64)}  # (B, T, 4, H, W), as the comment says
    exec_snippet(find("docs/models.md", "from uwlpd.models import build_model").text, "docs/models.md", names)
    assert tuple(names["logits"].shape) == (1, 3, 2, 48, 64)  # type: ignore[attr-defined]
    confidence = names["confidence"]
    assert tuple(confidence.shape) == (1, 3, 48, 64)  # type: ignore[attr-defined]
    assert float(confidence.detach().min()) >= 0 and float(confidence.detach().max()) <= 1  # type: ignore[attr-defined]


@runs(("docs/models.md", "from uwlpd.loaders import FrameDataset, SequenceDataset"))
def test_the_loader_snippet_serves_frames_and_windows(ds_room: Path) -> None:
    pytest.importorskip("torch")
    names: dict[str, object] = {}
    exec_snippet(find("docs/models.md", "from uwlpd.loaders import FrameDataset, SequenceDataset").text,
                 "docs/models.md", names)
    frames, windows = names["frames"], names["windows"]
    assert len(frames) > 0 and len(windows) > 0  # type: ignore[arg-type]
    assert tuple(frames[0]["input"].shape) == (4, 160, 160)  # type: ignore[index]
    gray, flow = windows[0]["input"]  # type: ignore[index]
    assert tuple(gray.shape) == (32, 1, 300, 400) and tuple(flow.shape) == (32, 3, 300, 400)


@runs(("docs/evaluation.md", "from uwlpd.evaluation import precision_recall"))
def test_the_evaluation_snippet_on_a_demo_trial(demo_dataset: str, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2

    import uwlpd
    from uwlpd.evaluation import default_thresholds

    with uwlpd.open_dataset(demo_dataset) as ds:
        truth = np.asarray(ds.trials["synth-0000-0001"].labels.liquid[-8:])  # poured by then
    # a plausible prediction: the truth, blurred and shifted by a pixel
    pred = np.stack([cv2.GaussianBlur(np.roll(t, 1, axis=1).astype(np.float32), (5, 5), 1.5) for t in truth])
    names: dict[str, object] = {"pred": pred, "truth": truth, "thresholds": default_thresholds(),
                                "trials": [(pred[:4], truth[:4]), (pred[4:], truth[4:])]}
    exec_snippet(find("docs/evaluation.md", "from uwlpd.evaluation import precision_recall").text,
                 "docs/evaluation.md", names)
    aucs = capsys.readouterr().out
    values = [float(v) for v in re.findall(r"\d: (?:np\.float64\()?([\d.]+)", aucs)]
    assert len(values) == 5 and all(0 <= v <= 1 for v in values), aucs
    streamed, whole = names["curves"], names["precision_recall_curves"](pred, truth, (0, 1, 2, 4, 8))  # type: ignore[operator]
    for slack in (0, 1, 2, 4, 8):
        np.testing.assert_allclose(streamed[slack].recall, whole[slack].recall)  # type: ignore[index]


@runs(("docs/evaluation.md", "histogram method:"))
def test_the_pr_benchmark_prints_the_lines_shown() -> None:
    """``tools/bench_pr.py`` on 20 frames, the brute force on 2 (the docs' run: 450 and 15)."""
    done = python(["tools/bench_pr.py", "--frames", "20", "--brute-frames", "2"])
    assert done.returncode == 0, done.stdout + done.stderr
    shown = find("docs/evaluation.md", "histogram method:").text.splitlines()
    real = [line for line in done.stdout.splitlines() if line.strip()]

    def shape(line: str) -> str:
        return re.sub(r"\d[\d.,]*\d|\d", "N", line)  # numbers, "1,072" too

    shapes = [shape(line) for line in real]
    found = [shapes.index(shape(line)) for line in shown]  # each line shown, in the tool's order
    assert found == sorted(found), real
    assert real[found[-1]].endswith("results equal on the subset: True")
