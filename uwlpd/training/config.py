"""Training parameters: the paper's recipe as defaults, and what data a run trains on.

The defaults are the paper's (Learning Methodology, "Detection"): Adam with learning rate 1e-4
and default momenta; softmax cross-entropy with every not-liquid pixel's loss weighted 0.1;
61,000 iterations of pre-training on 160x160 crops around liquid, then 61,000 on full 400x300
frames; batch 32 for the FCN, 1 for the MF-FCN (windows of 32 frames), 5 for the LSTM-FCN
(unrolled 32 frames). Which data is a run's choice; everything else a run is made of is here.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from uwlpd.loaders.inputs import CROP_PX, FULL_SIZE, INPUT_KINDS
from uwlpd.meta.base import ParamsModel

MODEL_NAMES = ("fcn", "mf-fcn", "lstm-fcn")
"""Networks a run can train (``uwlpd.models.MODELS``)."""

PAPER_BATCH = {"fcn": 32, "mf-fcn": 1, "lstm-fcn": 5}
"""The paper's batch size per network."""

Phase = Literal["pretrain", "full"]

RESUMABLE_CHANGES = frozenset(
    {"steps", "checkpoint_every", "keep_checkpoints", "log_every", "workers", "threads", "device"}
)
"""Fields a resumed run may change; every other field must equal the stored run's."""


class TrainParams(ParamsModel):
    """How a network is trained (``run.json`` keeps them; ``uwlpd train`` flags set them).

    Attributes:
        model: ``fcn``, ``mf-fcn`` or ``lstm-fcn``.
        inputs: input type (``rgb``, ``gray``, ``flow``, ``rgb+flow``, ``gray+flow``, ``objects``).
        fusion: ``early`` or ``late`` (two-image inputs only).
        target: ``liquid`` (visible; detection) or ``liquid_all`` (sim; tracking).
        size: (width, height) full frames are resized to (paper: 400x300).
        crop_px: side of the square pre-training crops around liquid (paper: 160).
        pretrain_steps: optimizer steps on crops (paper: 61,000); 0 skips pre-training.
        steps: optimizer steps on full frames after pre-training (paper: 61,000).
        batch_size: samples per step; None = the paper's (32 FCN, 1 MF-FCN, 5 LSTM-FCN).
        lr: Adam learning rate (paper: 1e-4; default momenta).
        not_liquid_weight: loss weight of not-liquid pixels (paper: 0.1).
        window: MF-FCN frames per sample (paper: 32).
        unroll: LSTM-FCN frames per sample, the back-propagation length (paper: 32).
        stride: frames between the starts of two training windows (MF-FCN, LSTM-FCN);
            None = 8, a toolkit choice (the paper does not say).
        seed: seeds the weights, the sample order and the crops.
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
    inputs: str = "gray+flow"
    fusion: Literal["early", "late"] = "early"
    target: Literal["liquid", "liquid_all"] = "liquid"
    size: tuple[int, int] = FULL_SIZE
    crop_px: int = Field(CROP_PX, gt=0)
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

    @field_validator("inputs")
    @classmethod
    def _known_inputs(cls, value: str) -> str:
        if value not in INPUT_KINDS:
            raise ValueError(f"unknown inputs {value!r}; known: {', '.join(INPUT_KINDS)}")
        return value

    @field_validator("size")
    @classmethod
    def _positive_size(cls, value: tuple[int, int]) -> tuple[int, int]:
        if min(value) < 1:
            raise ValueError(f"size must be positive (width, height), got {value}")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> TrainParams:
        if self.fusion == "late" and len(INPUT_KINDS[self.inputs]) != 2:
            raise ValueError(f"late fusion needs two inputs (rgb+flow, gray+flow), not {self.inputs!r}")
        if self.pretrain_steps and self.crop_px > min(self.size):
            raise ValueError(f"a {self.crop_px}px crop does not fit {self.size[0]}x{self.size[1]} frames")
        if self.pretrain_steps + self.steps == 0:
            raise ValueError("nothing to train: pretrain_steps and steps are both 0")
        return self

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
