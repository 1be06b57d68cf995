"""The frame index and frame queries: values against the label arrays, the join with trial
variables, the query against a brute-force filter, and datasets written without the index."""

from __future__ import annotations

import ast
import builtins
import inspect
import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import uwlpd
from uwlpd.errors import LayoutError, QuerySyntaxError, UnknownFieldError
from uwlpd.meta.trial import parse_trial_meta
from uwlpd.store import frame_query, frame_table, frames, layout
from uwlpd.store.examples import FRAME_PERIOD_NS
from uwlpd.store.frame_table import FRAME_FIELDS
from uwlpd.store.query import matches
from uwlpd.store.query_syntax import parse
from uwlpd.store.validate import validate_dataset

from ..conftest import make_robot, make_sim


def _robot_with_gaps(trial_id: str, seed: int, **variables: Any) -> tuple[Any, dict[str, Any]]:
    """A robot trial of 9 frames whose stamps miss a frame after frame 3 and two after frame 6."""
    meta, arrays = make_robot(trial_id, seed=seed, frames=9, **variables)
    steps = np.array([0, 1, 2, 3, 5, 6, 7, 10, 11], dtype=np.int64)
    arrays["time_ns"] = arrays["time_ns"][0] + FRAME_PERIOD_NS * steps
    return meta, arrays


def _trials() -> list[tuple[Any, dict[str, Any]]]:
    r0 = _robot_with_gaps("r0", 0, source="mug", fill=60)
    r0[1][frames.SYNC_DEPTH_RESIDUAL] = np.arange(9, dtype=np.int64) * 1000
    r0[1][frames.SYNC_THERMAL_RESIDUAL] = np.arange(9, dtype=np.int64)[::-1] * 7
    r1 = make_robot("r1", seed=1, frames=6, source="cup", fill=90)
    meta = r1[0].model_dump(mode="json")
    meta["onset_frame"] = 4  # given by the recording: it wins over the labels
    s0 = make_sim("s0", seed=2, frames=5)
    return [r0, (parse_trial_meta(meta), r1[1]), s0]


@pytest.fixture
def trials() -> list[tuple[Any, dict[str, Any]]]:
    return _trials()


def _write(path: Path, trials: list[tuple[Any, dict[str, Any]]]) -> Path:
    with uwlpd.create_dataset(path, {"name": "frames"}) as writer:
        for meta, arrays in trials:
            writer.add_trial(meta, arrays)
    return path


def _by_hand(meta: Any, arrays: dict[str, Any]) -> dict[str, list[Any]]:
    """Every frame field of one trial, worked out frame by frame with plain Python."""
    stamps = [int(t) for t in arrays["time_ns"]]
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    median = sorted(gaps)[len(gaps) // 2]
    liquid = [int(frame.sum()) for frame in arrays["labels/liquid"]]
    onset = meta.onset_frame if meta.onset_frame is not None else next(i for i, n in enumerate(liquid) if n)
    n = len(stamps)
    residual = {k: [int(v) for v in arrays[s]] if s in arrays else [None] * n for s, k in frames.SYNC_INPUTS.items()}
    return {
        "frame": list(range(n)), "time_ns": stamps, "liquid_px": liquid,
        "valid_px": [int(f.sum()) for f in arrays["labels/valid"]] if "labels/valid" in arrays else [None] * n,
        "onset": [i >= onset for i in range(n)],
        "depth_residual_ns": residual["depth_residual_ns"], "thermal_residual_ns": residual["thermal_residual_ns"],
        "dropped_before": [i > 0 and gaps[i - 1] > 1.5 * median for i in range(n)],
        "dropped_after": [i < n - 1 and gaps[i] > 1.5 * median for i in range(n)],
    }


@pytest.mark.parametrize("suffix", ["ds.zarr", "ds.h5"])
def test_frame_fields_equal_the_label_arrays(tmp_path: Path, trials: list[tuple[Any, dict[str, Any]]],
                                             suffix: str) -> None:
    path = _write(tmp_path / suffix, trials)
    with uwlpd.open_dataset(path) as ds:
        table = ds.frames
        assert table.computed == [] and len(table) == 9 + 6 + 5
        stored = ds.trials["r0"][layout.FRAME_INDEX]
        assert stored.attrs["columns"] == list(layout.FRAME_INDEX_COLUMNS)
        assert layout.FRAME_INDEX in ds.backend.commit_record(layout.trial_path("r0"))["arrays"]  # type: ignore[index]
        assert frames.SYNC_DEPTH_RESIDUAL not in ds.trials["r0"].arrays
        everything = table.all()
        for meta, arrays in trials:
            rows = [i for i, t in enumerate(everything.trial_ids) if t == meta.trial_id]
            expected = _by_hand(meta, arrays)
            for name in FRAME_FIELDS:
                assert [everything.values(name)[i] for i in rows] == expected[name], (meta.trial_id, name)
    r0 = _by_hand(*trials[0])
    assert r0["dropped_before"] == [False, False, False, False, True, False, False, True, False]
    assert r0["dropped_after"] == [False, False, False, True, False, False, True, False, False]


def test_bad_sync_residuals_are_named(tmp_path: Path) -> None:
    meta, arrays = make_robot("r0", frames=5)
    arrays[frames.SYNC_THERMAL_RESIDUAL] = np.zeros(4, dtype=np.int64)
    with uwlpd.create_dataset(tmp_path / "ds.zarr", {"name": "x"}) as writer, \
            pytest.raises(LayoutError, match=r"trial 'r0': sync/thermal_residual_ns must be \(5,\) integers"):
        writer.add_trial(meta, arrays)


def test_join_with_trial_variables(tmp_path: Path, trials: list[tuple[Any, dict[str, Any]]]) -> None:
    with uwlpd.open_dataset(_write(tmp_path / "ds.zarr", trials)) as ds:
        got = ds.query_frames('liquid_px > 20 and source == "mug"').pairs()
        expected = [(meta.trial_id, int(i)) for meta, arrays in trials if meta.variables.source == "mug"
                    for i in np.flatnonzero(arrays["labels/liquid"].reshape(len(arrays["time_ns"]), -1).sum(1) > 20)]
        assert got == expected and ("r0", 8) in got and not any(t == "r1" for t, _ in got)
        assert ds.query_frames('domain == "sim" or fill == 90 and onset == true').pairs() == \
            [("r1", 4), ("r1", 5)] + [("s0", i) for i in range(5)]
        assert ds.query_frames("valid_px == null").pairs() == [("s0", i) for i in range(5)]
        assert ds.query_frames('dropped_before == true and trial_id == "r0"').pairs() == [("r0", 4), ("r0", 7)]
        with pytest.raises(UnknownFieldError, match=r"'liquid_pix'.*did you mean 'liquid_px'"):
            ds.query_frames("liquid_pix > 3")
        with pytest.raises(QuerySyntaxError, match="use '==' to compare"):
            ds.query_frames("liquid_px = 3")


EXPRESSIONS = [
    "liquid_px > 100", "liquid_px >= 100.5", "liquid_px < 1e2", "liquid_px == 100.0", "liquid_px == 100.5",
    "liquid_px < 99999999999999999999999", "liquid_px > -99999999999999999999999", "time_ns > 1.7e18",
    "time_ns == 1700000000000000001", "frame in [0, 2, 2.0, true, \"2\", null]", "frame not in [1, 3]",
    "valid_px == null", "valid_px != null and valid_px < 150", "valid_px >= 0", "onset == true",
    "onset == 1", "onset > false", "onset != \"true\"", "liquid_px == true", "frame < \"z\"",
    "depth_residual_ns <= 3000 or thermal_residual_ns == 49", "not (dropped_after == true or frame >= 4)",
    'source == "mug" and liquid_px > 0', 'fill >= 60 and not onset == true or domain == "sim" and frame == 2',
    'target in ["bowl", "pan"] or (liquid_px > 50 and onset_frame == null)', "motion != \"high\"",
    "fill > 10 and fill < 95 and frame > 1",
]


@pytest.mark.parametrize("expression", EXPRESSIONS)
def test_frame_query_equals_brute_force(tmp_path: Path, expression: str) -> None:
    """Each answer equals the language's per-row semantics (uwlpd.store.query.matches) over one row
    dict per frame (trial row + frame fields), and, for the numeric parts, a numpy filter."""
    table = _table(tmp_path)
    everything = table.all()
    rows = table.catalog.rows
    frame_rows = [{**rows[t], **{n: everything.values(n)[i] for n in FRAME_FIELDS}}
                  for i, t in enumerate(table.trial_index.tolist())]
    expr = parse(expression)
    expected = [i for i, row in enumerate(frame_rows) if matches(expr, row)]
    assert table.query(expression).rows.tolist() == expected


def test_numpy_filter_agrees(tmp_path: Path) -> None:
    table = _table(tmp_path)
    liquid = table.column("liquid_px").values
    mug = np.array([r.get("source") == "mug" for r in table.catalog.rows])[table.trial_index]
    assert table.query('liquid_px > 20 and source == "mug"').rows.tolist() == \
        np.flatnonzero((liquid > 20) & mug).tolist()


_TABLE_CACHE: dict[str, Any] = {}


def _table(tmp_path: Path) -> frame_table.FrameTable:
    if "table" not in _TABLE_CACHE:
        trials = _trials() + [make_robot(f"x{i}", seed=10 + i, frames=7) for i in range(4)]
        with uwlpd.open_dataset(_write(tmp_path / "ds.zarr", trials)) as ds:
            _TABLE_CACHE["table"] = ds.frames
    table: frame_table.FrameTable = _TABLE_CACHE["table"]
    return table


def _write_as_before_1_4(path: Path, trials: list[tuple[Any, dict[str, Any]]],
                         monkeypatch: pytest.MonkeyPatch) -> None:
    """A dataset as a writer before format 1.4 left it: no frame index, format 1.3."""
    import uwlpd.store.writer as writer_module

    with monkeypatch.context() as patch:
        patch.setattr(writer_module, "with_frame_index",
                      lambda meta, arrays: {n: a for n, a in arrays.items() if n not in frames.SYNC_INPUTS})
        _write(path, trials)
    import zarr

    root = zarr.open_group(str(path), mode="r+")
    root.attrs[layout.FORMAT_ATTR] = "1.3"


def test_older_dataset_gives_the_same_answers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              trials: list[tuple[Any, dict[str, Any]]]) -> None:
    new, old = tmp_path / "new.zarr", tmp_path / "old.zarr"
    _write(new, trials)
    _write_as_before_1_4(old, trials, monkeypatch)
    with uwlpd.open_dataset(new) as a, uwlpd.open_dataset(old) as b:
        assert b.format_version == (1, 3) and layout.FRAME_INDEX not in b.trials["r0"].arrays
        assert b.frames.computed == ["r0", "r1", "s0"] and a.frames.computed == []
        for expression in EXPRESSIONS:
            if "residual" not in expression:  # only the sync step knows them
                assert a.query_frames(expression).pairs() == b.query_frames(expression).pairs(), expression
        assert b.query_frames("depth_residual_ns == null").pairs() == b.frames.all().pairs()
    report = validate_dataset(str(old))
    assert report.ok and any("3 trial(s) have no frame index" in w for w in report.warnings)
    assert not any("frame index" in w for w in validate_dataset(str(new), deep=True).warnings)


def test_convert_keeps_the_residuals_and_validate_checks_the_index(tmp_path: Path,
                                                                   trials: list[tuple[Any, dict[str, Any]]]) -> None:
    from uwlpd.store.convert import convert_dataset

    src = _write(tmp_path / "a.zarr", trials)
    convert_dataset(src, tmp_path / "b.h5")
    with uwlpd.open_dataset(src) as a, uwlpd.open_dataset(tmp_path / "b.h5") as b:
        assert a.frames.all().to_rows() == b.frames.all().to_rows()
        assert b.query_frames("depth_residual_ns == 8000").pairs() == [("r0", 8)]
    import zarr

    index = zarr.open_array(str(src / layout.trial_path("r1") / layout.FRAME_INDEX), mode="r+")
    assert validate_dataset(str(src)).ok
    values = index[...]
    values[2, frames.COLUMN["liquid_px"]] += 1
    index[...] = values  # bytes other than those committed: the commit record catches it
    assert any("trials/r1/cache/frame_index" in p for p in validate_dataset(str(src)).problems)


class _Stored:
    """A stored frame index: values and attributes."""

    def __init__(self, values: np.ndarray, columns: list[str]) -> None:
        self.values, self.shape, self.attrs = values, values.shape, {"columns": columns}

    def __getitem__(self, key: Any) -> np.ndarray:
        return self.values[key]


def test_index_problems_name_what_differs(trials: list[tuple[Any, dict[str, Any]]]) -> None:
    meta, arrays = trials[1]
    good = frames.frame_index(meta, arrays)
    columns = list(layout.FRAME_INDEX_COLUMNS)
    assert frames.index_problems(meta, {**arrays, layout.FRAME_INDEX: _Stored(good, columns)}, deep=True) == []
    bad = good.copy()
    bad[2, frames.COLUMN["liquid_px"]] += 1
    bad[0, frames.COLUMN["onset"]] = 1
    stored = {**arrays, layout.FRAME_INDEX: _Stored(bad, columns)}
    assert frames.index_problems(meta, stored) == []  # only --deep recomputes the labels' columns
    assert frames.index_problems(meta, stored, deep=True) == [
        "trial 'r1': cache/frame_index: column(s) liquid_px, onset differ from the trial's labels and stamps; "
        "re-write the trial"]
    shifted = good.copy()
    shifted[:, frames.COLUMN["time_ns"]] += 1
    assert "time_ns column differs" in frames.index_problems(meta, {**arrays, layout.FRAME_INDEX:
                                                                    _Stored(shifted, columns)})[0]
    renamed = {**arrays, layout.FRAME_INDEX: _Stored(good, columns[::-1])}
    assert "its columns attribute is" in frames.index_problems(meta, renamed)[0]


def test_tables_out(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    table = _table(tmp_path)
    selected = table.query("frame < 2")
    arrow = selected.to_arrow()
    assert arrow.column_names == list(frame_table.OUTPUT_COLUMNS)
    assert arrow.to_pylist() == selected.to_rows()
    selected.to_parquet(tmp_path / "f.parquet")
    assert pq.read_table(tmp_path / "f.parquet").to_pylist() == selected.to_rows()
    frame = selected.to_pandas()
    assert str(frame["valid_px"].dtype) == "Int64" and str(frame["onset"].dtype) == "boolean"
    lines = selected.to_csv().splitlines()
    assert lines[0] == ",".join(frame_table.OUTPUT_COLUMNS) and len(lines) == len(selected) + 1


def test_hostile_frame_queries_execute_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    table = _table(tmp_path)

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("frame queries must never evaluate code")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    target = tmp_path / "pwned"
    for expression in (f"__import__('os').system('touch {target}')",
                       f'liquid_px > 1 or __import__("os").system("touch {target}")',
                       "liquid_px > 1; import os", "frame == 1 -- ' OR 1=1"):
        with pytest.raises(QuerySyntaxError):
            table.query(expression)
    assert not target.exists()


@pytest.mark.parametrize("module", [frame_query, frame_table, frames])
def test_frame_modules_never_call_eval_exec_or_compile(module: object) -> None:
    tree = ast.parse(inspect.getsource(module))  # type: ignore[arg-type]
    calls = [node.func for node in ast.walk(tree) if isinstance(node, ast.Call)]
    called = {func.id for func in calls if isinstance(func, ast.Name)}
    assert called and not called & {"eval", "exec", "compile", "__import__", "getattr", "open"}
