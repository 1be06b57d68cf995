"""Training parameters: the paper's recipe as defaults, and what data a run trains on.

The defaults are the paper's (Learning Methodology, "Detection"): Adam with learning rate 1e-4
and default momenta; softmax cross-entropy with every not-liquid pixel's loss weighted 0.1;
61,000 iterations of pre-training on 160x160 crops around liquid, then 61,000 on full 400x300
frames; batch 32 for the FCN, 1 for the MF-FCN (windows of 32 frames), 5 for the LSTM-FCN
(unrolled 32 frames). Which data is a run's choice; everything else a run is made of is here.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from uwlpd.loaders.inputs import CROP_PX
from uwlpd.loaders.params import LoaderParams
from uwlpd.loaders.selection import select_trials
from uwlpd.meta.base import ParamsModel
from uwlpd.store.dataset import Dataset, open_dataset

MODEL_NAMES = ("fcn", "mf-fcn", "lstm-fcn")
"""Networks a run can train (``uwlpd.models.MODELS``)."""

PAPER_BATCH = {"fcn": 32, "mf-fcn": 1, "lstm-fcn": 5}
"""The paper's batch size per network."""

Phase = Literal["pretrain", "full"]

RESUMABLE_CHANGES = frozenset(
    {"steps", "checkpoint_every", "keep_checkpoints", "log_every", "workers", "threads", "device"}
)
"""Fields a resumed run may change; every other field must equal the stored run's."""


LOADER_OPTIONS = {"inputs": "inputs", "fusion": "fusion", "target": "label", "label": "label", "size": "size",
                  "crop_px": "crop_px", "ignore_invalid": "ignore_invalid", "flow_cache": "flow_cache"}
"""Flat names (``uwlpd train`` options, ``run.json`` before the loader was nested) -> the
:class:`~uwlpd.loaders.LoaderParams` field they set; ``target`` is the old name of ``label``."""

TRAIN_LOADER_DEFAULTS: dict[str, Any] = {"inputs": "gray+flow", "crop_px": CROP_PX}
"""Where a training run's loader differs from :class:`~uwlpd.loaders.LoaderParams`' own defaults."""


def _nest_loader(data: dict[str, Any]) -> dict[str, Any]:
    """Move flat loader options into ``loader`` (over the training defaults); ``seed`` seeds the crops
    too unless the loader sets its own."""
    given = data.get("loader") or {}
    if isinstance(given, LoaderParams):
        given = given.model_dump(include=given.model_fields_set)
    loader = {**TRAIN_LOADER_DEFAULTS, **given}
    rest = {}
    for key, value in data.items():
        if key in LOADER_OPTIONS:
            loader[LOADER_OPTIONS[key]] = value
        elif key != "loader":
            rest[key] = value
    if "seed" in rest and "seed" not in given:
        loader["seed"] = rest["seed"]
    return {**rest, "loader": loader}


class TrainParams(ParamsModel):
    """How a network is trained (``run.json`` keeps them; ``uwlpd train`` flags set them).

    The data side is one :class:`~uwlpd.loaders.LoaderParams`, ``loader``: its ``inputs``,
    ``fusion``, ``label``, ``size``, ``crop_px`` (the pre-training crop; full-frame steps use
    whole frames), ``ignore_invalid`` and ``flow_cache``. They may also be given flat
    (``TrainParams(inputs="rgb", size=(64, 48))``, the ``uwlpd train`` options, and ``run.json``
    files written before the loader was nested, with ``target`` for ``label``): they are moved
    into ``loader``. Loader fields not given take the recipe's defaults: ``gray+flow`` inputs,
    160 px crops, and ``seed`` for the crops.

    Attributes:
        model: ``fcn``, ``mf-fcn`` or ``lstm-fcn``.
        loader: inputs, fusion, label, size (paper: 400x300), pre-training crop (paper: 160),
            whether the loss ignores pixels outside ``valid`` (paper: no), crop seed.
        pretrain_steps: optimizer steps on crops (paper: 61,000); 0 skips pre-training.
        steps: optimizer steps on full frames after pre-training (paper: 61,000).
        batch_size: samples per step; None = the paper's (32 FCN, 1 MF-FCN, 5 LSTM-FCN).
        lr: Adam learning rate (paper: 1e-4; default momenta).
        not_liquid_weight: loss weight of not-liquid pixels (paper: 0.1).
        window: MF-FCN frames per sample (paper: 32).
        unroll: LSTM-FCN frames per sample, the back-propagation length (paper: 32).
        stride: frames between the starts of two training windows (MF-FCN, LSTM-FCN);
            None = 8, a toolkit choice (the paper does not say).
        seed: seeds the weights and the sample order (and the crops, unless ``loader.seed`` is given).
        workers: DataLoader worker processes (0 = load in the training process).
        threads: torch CPU threads; None leaves torch's default.
        device: where the network trains: ``auto`` (a CUDA GPU when there is one, else the
            CPU), ``cpu``, ``cuda`` or ``cuda:N``; a resumed run may move.
        checkpoint_every: steps between checkpoints (one is also written at the end of each phase).
        keep_checkpoints: checkpoints kept (the newest); 0 keeps all.
        log_every: steps between lines of the metrics log.
        init_from: a run directory or checkpoint whose weights of the same name and shape start
            this run (the paper starts the LSTM-FCN from the pre-trained FCN); None = random.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "training parameters"

    model: Literal["fcn", "mf-fcn", "lstm-fcn"] = "fcn"
    loader: LoaderParams = Field(default_factory=lambda: LoaderParams(**TRAIN_LOADER_DEFAULTS))
    pretrain_steps: int = Field(61_000, ge=0)
    steps: int = Field(61_000, ge=0)
    batch_size: int | None = Field(None, gt=0)
    lr: float = Field(1e-4, gt=0)
    not_liquid_weight: float = Field(0.1, ge=0)
    window: int = Field(32, gt=0)
    unroll: int = Field(32, gt=0)
    stride: int | None = Field(None, gt=0)
    seed: int = Field(0, ge=0)
    workers: int = Field(2, ge=0)
    threads: int | None = Field(None, gt=0)
    checkpoint_every: int = Field(1000, gt=0)
    keep_checkpoints: int = Field(3, ge=0)
    log_every: int = Field(10, gt=0)
    init_from: str | None = None
    device: str = "auto"

    @model_validator(mode="before")
    @classmethod
    def _flat_loader_options(cls, data: Any) -> Any:
        return _nest_loader(data) if isinstance(data, dict) else data

    @model_validator(mode="after")
    def _consistent(self) -> TrainParams:
        crop, size = self.loader.crop_px, self.loader.size
        if self.pretrain_steps and crop is None:
            raise ValueError("pre-training needs crops: set crop_px, or pretrain_steps 0")
        if self.pretrain_steps and crop is not None and crop > min(size):
            raise ValueError(f"a {crop}px crop does not fit {size[0]}x{size[1]} frames")
        if self.pretrain_steps + self.steps == 0:
            raise ValueError("nothing to train: pretrain_steps and steps are both 0")
        return self

    def phase_loader(self, phase: Phase) -> LoaderParams:
        """The loader of a phase: crops in pre-training, full frames after."""
        return self.loader if phase == "pretrain" else self.loader.model_copy(update={"crop_px": None})

    def flat(self) -> dict[str, Any]:
        """The parameters by their ``uwlpd train`` option names (``target`` for ``loader.label``)."""
        out = self.model_dump(exclude={"loader"})
        loader = self.loader.model_dump()
        out.update({option: loader[name] for option, name in LOADER_OPTIONS.items() if option != "label"})
        return out

    @property
    def batch(self) -> int:
        """Samples per step: ``batch_size`` or the paper's for the model."""
        return self.batch_size or PAPER_BATCH[self.model]

    @property
    def total_steps(self) -> int:
        """Pre-training plus full-frame steps."""
        return self.pretrain_steps + self.steps

    @property
    def frames_per_sample(self) -> int:
        """1 (FCN), ``window`` (MF-FCN) or ``unroll`` (LSTM-FCN)."""
        return {"fcn": 1, "mf-fcn": self.window, "lstm-fcn": self.unroll}[self.model]

    @property
    def window_stride(self) -> int:
        """Frames between training windows (``stride``, default 8)."""
        return self.stride or 8

    def phase_of(self, step: int) -> Phase:
        """The phase step ``step`` (0-based) belongs to."""
        return "pretrain" if step < self.pretrain_steps else "full"

    def phases(self) -> list[tuple[Phase, int, int]]:
        """(phase, first step, end step) of each phase with steps."""
        spans: list[tuple[Phase, int, int]] = [("pretrain", 0, self.pretrain_steps),
                                               ("full", self.pretrain_steps, self.total_steps)]
        return [s for s in spans if s[2] > s[1]]

    def model_options(self) -> dict[str, int]:
        """Constructor options of the model (``frames`` for the MF-FCN)."""
        return {"frames": self.window} if self.model == "mf-fcn" else {}


class DataSelection(BaseModel):
    """What a run trains (or an evaluation runs) on.

    Attributes:
        dataset: path or URL of the dataset.
        query: keep trials matching this query.
        split: keep trials of this split of the dataset's release.
        trials: explicit trial ids (default all); the resolved list is kept in ``run.json``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    dataset: str
    query: str | None = None
    split: str | None = None
    trials: tuple[str, ...] | None = None

    def select(self, dataset: Dataset) -> list[str]:
        """The ids this selection names in an open dataset, in order: ``trials`` (or all), narrowed
        to the query and to the split, which is resolved here through the dataset's release
        (:func:`uwlpd.release.splits.split_trial_ids`) so the loaders only ever see ids.

        Raises:
            LoaderError: a trial id is not in the dataset.
            QueryError: a bad query.
            SplitError: the dataset is not in a release, or the release has no such split.
        """
        ids = select_trials(dataset, self.trials, self.query)
        if self.split is not None:
            from uwlpd.release.splits import split_trial_ids

            in_split = set(split_trial_ids(dataset, self.split))
            ids = [t for t in ids if t in in_split]
        return ids

    def trial_ids(self) -> list[str]:
        """:meth:`select` on the dataset, opened for the purpose."""
        with open_dataset(self.dataset) as ds:
            return self.select(ds)
