"""Color codec benchmark: size, fidelity and read speed of each ``--color-codec`` against video.

Part 1, fidelity, on real and synthetic camera color, each frame encoded with the store's own chunk codecs
(:mod:`uwlpd.store.color_codecs`; ``lossless`` is the blosc lz4 chunk codec and its plain-copy rule):

- PrimeSense: the 5 real 640x480 color frames of ``../shared/data/rgbd-primesense``;
- flow pairs: the 2 real OpenCV optical-flow pairs (basketball 640x480, rubberwhale 584x388);
- synthetic: a 640x480 robot trial with sensor noise (``tools/bench_store.py``'s ``realistic_trial``);

bytes ratio against raw RGB, PSNR and SSIM (:mod:`uwlpd.evaluation.image_quality`) against the frames
written, encode MB/s of raw RGB per core (one thread). The video rows encode each source as one clip.

Part 2, reads, on one stored 640x480 trial per setting (96 frames, the PrimeSense frames played forwards and
back, labels of the synthetic trial): random frame + ``labels/liquid`` reads/s and 32-frame sequential
reads/s (color + labels) with ``--threads`` reader threads, and rgb frames/s through the DataLoader
(2 workers, ``tools/bench_loaders.py``). The anchor is LeRobot's video layout, measured in the same run on the
same frames: AV1 (libsvtav1, CRF 30, a keyframe every 2 frames, yuv420p) in one MP4 per trial, a random frame
decoded with PyAV by seeking to the keyframe before it and decoding forwards (labels read from the store, as
a video dataset keeps them beside the video). The settings and the anchor take turns within each try; the
best try counts (the machine is shared).

    python tools/bench_color.py [--threads 2] [--tries 3] [--reads 1500] [--no-loader]

Needs PyAV for the video rows (``pip install 'uwlpd[video]'``); without it they are skipped with a note.
"""

from __future__ import annotations

import argparse
import glob
import io
import os
import random
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import uwlpd
from uwlpd.evaluation.image_quality import psnr_db, ssim
from uwlpd.meta.color_codec import ColorCodec, parse_color_codec
from uwlpd.store.color_codecs import ImageChunkCodec, zarr_serializer
from uwlpd.store.examples import robot_meta
from uwlpd.store.layout import FAST
from uwlpd.store.writer import DatasetWriter
from uwlpd.store.zarr_backend import zarr_compressor
from uwlpd.store.zarr_chunks import BloscChunkCodec

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
SETTINGS = ("lossless", "jpeg:95", "jpeg:90", "jpeg:85", "jpegxl:lossless", "jpegxl:90")
ANCHOR = "av1 crf30 g2 (LeRobot)"
FRAMES = 96
os.environ.setdefault("SVT_LOG", "1")  # libsvtav1: errors only


# --- sources --------------------------------------------------------------------------------------


def rgb(path: str) -> np.ndarray:
    image: np.ndarray = cv2.cvtColor(cv2.imread(path), cv2.COLOR_BGR2RGB)
    return image


def sources() -> dict[str, list[list[np.ndarray]]]:
    """Source name -> clips (lists of same-size RGB frames)."""
    from bench_store import realistic_trial

    out: dict[str, list[list[np.ndarray]]] = {}
    prime = sorted(glob.glob(str(SHARED / "rgbd-primesense" / "color" / "*.jpg")))
    if prime:
        out["PrimeSense"] = [[rgb(p) for p in prime]]
    flow = SHARED / "opencv-flow-pairs"
    pairs = [[rgb(str(flow / f"{n}{i}.png")) for i in (1, 2)] for n in ("basketball", "rubberwhale")
             if (flow / f"{n}1.png").exists()]
    if pairs:
        out["flow pairs"] = pairs
    out["synthetic"] = [list(realistic_trial(frames=16, seed=3)["color"])]
    return out


# --- codecs -----------------------------------------------------------------------------------------


def chunk_codec(codec: ColorCodec) -> Any:
    """The store's chunk codec for ``codec`` (``encode``/``decode_into`` of (1, H, W, 3) chunks)."""
    if codec.kind == "lossless":
        return BloscChunkCodec(zarr_compressor(FAST))
    serializer = zarr_serializer(codec)
    return ImageChunkCodec(codec.kind, codec.quality or 0, getattr(serializer, "effort", None))


def encode_clip(codec: Any, frames: list[np.ndarray], rounds: int = 3) -> tuple[list[bytes], float]:
    """Stored bytes of each frame and the encode seconds (one thread, the best of ``rounds``)."""
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        data = [b"".join(bytes(memoryview(b)) for b in codec.encode([f[None]])[0]) for f in frames]
        best = min(best, time.perf_counter() - start)
    return data, best


def decode_clip(codec: Any, data: list[bytes], like: list[np.ndarray]) -> list[np.ndarray]:
    out = []
    for blob, frame in zip(data, like, strict=True):
        decoded = np.empty((1, *frame.shape), np.uint8)
        codec.decode_into(memoryview(blob), decoded)
        out.append(decoded[0])
    return out


def av_module() -> Any:
    try:
        import av
    except ImportError:
        return None
    return av


def encode_video(frames: list[np.ndarray], crf: int = 30, gop: int = 2) -> bytes:
    """One MP4 clip: AV1 (libsvtav1) if PyAV has it, else H.264 (libx264); yuv420p, a keyframe every ``gop``."""
    av = av_module()
    name = "libsvtav1" if "libsvtav1" in av.codecs_available else "libx264"
    buffer = io.BytesIO()
    with av.open(buffer, mode="w", format="mp4") as container:
        stream = container.add_stream(name, rate=30)
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = "yuv420p"
        stream.codec_context.gop_size = gop
        stream.options = {"crf": str(crf), **({"svtav1-params": f"keyint={gop}"} if name == "libsvtav1" else {})}
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return buffer.getvalue()


def decode_video(path: str | io.BytesIO, first: int, count: int) -> list[np.ndarray]:
    """Frames ``first .. first+count-1`` of a clip, as LeRobot's PyAV decoding gets them: open the file, seek to
    the keyframe at or before ``first``, and decode forwards, each decoded frame converted to RGB (LeRobot's
    reader yields every frame from the keyframe on as an image and keeps those at the wanted times)."""
    av = av_module()
    with av.open(path) as container:
        stream = container.streams.video[0]
        stream.thread_count = 1
        step = round(1 / (stream.average_rate * stream.time_base))
        container.seek(first * step, stream=stream, backward=True, any_frame=False)
        out: list[np.ndarray] = []
        for frame in container.decode(stream):
            image = frame.to_ndarray(format="rgb24")
            if round(frame.pts / step) >= first:
                out.append(image)
                if len(out) == count:
                    break
    return out


# --- part 1: fidelity ---------------------------------------------------------------------------------


@dataclass
class Quality:
    raw: int = 0
    stored: int = 0
    encode_s: float = 0.0
    psnr: list[float] = field(default_factory=list)
    ssim: list[float] = field(default_factory=list)

    def row(self) -> str:
        finite = [p for p in self.psnr if np.isfinite(p)]
        shown = "lossless" if not finite else f"{np.mean(finite):.2f}"
        return (f"{self.raw / self.stored:7.1f}x {shown:>9s} {np.mean(self.ssim):7.4f} "
                f"{self.raw / 1e6 / self.encode_s:9.0f}")


def fidelity(clips: list[list[np.ndarray]], setting: str) -> Quality:
    q = Quality()
    for clip in clips:
        q.raw += sum(f.nbytes for f in clip)
        if setting == ANCHOR:
            start = time.perf_counter()
            data = encode_video(clip)
            q.encode_s += time.perf_counter() - start
            q.stored += len(data)
            decoded = decode_video(io.BytesIO(data), 0, len(clip))
        else:
            codec = chunk_codec(parse_color_codec(setting))
            blobs, seconds = encode_clip(codec, clip)
            q.encode_s += seconds
            q.stored += sum(len(b) for b in blobs)
            decoded = decode_clip(codec, blobs, clip)
        q.psnr += [psnr_db(a, b) for a, b in zip(clip, decoded, strict=True)]
        q.ssim += [ssim(a, b) for a, b in zip(clip, decoded, strict=True)]
    return q


def fidelity_table(settings: list[str]) -> None:
    print("\nfidelity (each frame by the store's chunk codec; video: one clip per source)")
    print(f"{'source':<12}{'setting':<24}{'ratio':>8} {'PSNR dB':>9} {'SSIM':>7} {'enc MB/s':>9}")
    for name, clips in sources().items():
        for setting in settings:
            print(f"{name:<12}{setting:<24}{fidelity(clips, setting).row()}", flush=True)


# --- part 2: reads ----------------------------------------------------------------------------------


def read_trial() -> dict[str, np.ndarray]:
    from bench_store import realistic_trial

    prime = sorted(glob.glob(str(SHARED / "rgbd-primesense" / "color" / "*.jpg")))
    arrays = realistic_trial(frames=FRAMES, seed=1)
    if prime:
        frames = [rgb(p) for p in prime]
        order = [*range(len(frames)), *range(len(frames) - 2, 0, -1)]
        arrays["color"] = np.stack([frames[order[t % len(order)]] for t in range(FRAMES)])
    return arrays


def rate(work: Callable[[random.Random], None], calls: int, threads: int) -> float:
    """Calls per second of ``work`` spread over ``threads`` threads."""
    def run(seed: int) -> None:
        rng = random.Random(seed)
        for _ in range(calls // threads):
            work(rng)

    pool = [threading.Thread(target=run, args=(i,)) for i in range(threads)]
    start = time.perf_counter()
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    return (calls // threads) * threads / (time.perf_counter() - start)


@dataclass
class Reads:
    stored: int = 0
    random: float = 0.0
    windows: float = 0.0
    loader: float = float("nan")


def store_readers(trial: Any) -> tuple[Callable[[random.Random], None], Callable[[random.Random], None]]:
    color, liquid = trial.color, trial["labels/liquid"]

    def one(rng: random.Random) -> None:
        i = rng.randrange(FRAMES)
        color[i]
        liquid[i]

    def window(rng: random.Random) -> None:
        s = rng.randrange(FRAMES - 31)
        color[s:s + 32]
        liquid[s:s + 32]

    return one, window


def video_readers(path: str, liquid: Any) -> tuple[Callable[[random.Random], None], Callable[[random.Random], None]]:
    def one(rng: random.Random) -> None:
        i = rng.randrange(FRAMES)
        decode_video(path, i, 1)
        liquid[i]

    def window(rng: random.Random) -> None:
        s = rng.randrange(FRAMES - 31)
        decode_video(path, s, 32)
        liquid[s:s + 32]

    return one, window


def loader_rate(path: Path) -> float:
    from bench_loaders import frames_per_s

    from uwlpd.loaders import FrameDataset, LoaderParams

    return frames_per_s(FrameDataset(path, params=LoaderParams(inputs="rgb")), 1, 16, repeats=1)


def reads_table(settings: list[str], args: argparse.Namespace, work: Path) -> None:
    arrays = read_trial()
    raw = arrays["color"].nbytes
    paths: dict[str, Path] = {}
    for setting in settings:
        path = work / f"{setting.replace(':', '_')}.zarr"
        with DatasetWriter.create(path, {"name": "bench-color"}, color_codec=setting) as writer:
            writer.add_trial(robot_meta("t0", np.random.default_rng(0)), arrays)
        paths[setting] = path
    video = str(work / "t0.mp4")
    if av_module() is not None:
        Path(video).write_bytes(encode_video(list(arrays["color"])))
    results = {s: Reads(stored=du(paths[s] / "trials" / "t0" / "color")) for s in settings}
    opened = {s: uwlpd.open_dataset(paths[s]) for s in settings}
    rows = list(settings)
    if av_module() is not None:
        results[ANCHOR] = Reads(stored=os.path.getsize(video))
        rows.append(ANCHOR)
    trials = {s: opened[s].trial("t0") for s in settings}
    readers = {s: store_readers(trials[s]) for s in settings}
    if ANCHOR in results:
        readers[ANCHOR] = video_readers(video, trials["lossless"]["labels/liquid"])
    for _ in range(args.tries):
        for name in rows:
            one, window = readers[name]
            reads = args.reads if name != ANCHOR else max(60, args.reads // 10)
            results[name].random = max(results[name].random, rate(one, reads, args.threads))
            results[name].windows = max(results[name].windows, rate(window, max(12, reads // 40), args.threads))
    if not args.no_loader:
        for s in settings:
            results[s].loader = loader_rate(paths[s])
    for ds in opened.values():
        ds.close()
    anchor = results.get(ANCHOR)
    print(f"\nreads: one 640x480 trial of {FRAMES} frames, {args.threads} reader threads, best of {args.tries} tries")
    print(f"{'setting':<24}{'ratio':>7}{'random/s':>10}{'x anchor':>9}{'32-frame/s':>11}{'frames/s':>9}"
          f"{'loader fps':>11}")
    for name in rows:
        r = results[name]
        vs = f"{r.random / anchor.random:8.1f}x" if anchor else "        -"
        loader = "" if np.isnan(r.loader) else f"{r.loader:11.0f}"
        print(f"{name:<24}{raw / r.stored:6.1f}x{r.random:10.0f}{vs}{r.windows:11.1f}{32 * r.windows:9.0f}{loader}")


def du(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def cpu_pressure() -> str:
    try:
        with open("/proc/pressure/cpu") as fh:
            return fh.readline().strip()
    except OSError:
        return "n/a"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--tries", type=int, default=3)
    parser.add_argument("--reads", type=int, default=1500, help="random reads per try and setting")
    parser.add_argument("--settings", default=",".join(SETTINGS))
    parser.add_argument("--no-loader", action="store_true", help="skip the DataLoader column")
    parser.add_argument("--skip-fidelity", action="store_true")
    parser.add_argument("--dir", default=None, help="parent of the temporary directory")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    settings = [s.strip() for s in args.settings.split(",") if s.strip()]
    print(f"cpu pressure before: {cpu_pressure()}; {os.cpu_count()} cpus")
    if av_module() is None:
        print("PyAV is not installed (pip install 'uwlpd[video]'): no video rows")
    if not args.skip_fidelity:
        fidelity_table(settings + ([ANCHOR] if av_module() is not None else []))
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        reads_table(settings, args, Path(tmp))
    print(f"cpu pressure after: {cpu_pressure()}")


if __name__ == "__main__":
    main()
