"""Compare the Python bindings of libjpeg-turbo on real camera color (the PrimeSense frames).

For each binding: bytes ratio and PSNR at one quality, encode and decode time per 640x480 frame
(the best of several rounds, so other load on the machine counts less), and how much of a
pure-Python loop survives while another thread encodes or decodes (1.0: the GIL is released
for the whole call; 0.5 or less: the call holds it).

    python tools/bench_jpeg_bindings.py [--quality 95] [--rounds 5]

Bindings that are not installed are skipped with a note. PyTurboJPEG needs the system library
(``apt-get install libturbojpeg0``; PyTurboJPEG 1.x for libjpeg-turbo 2.x).
"""

from __future__ import annotations

import argparse
import glob
import os
import threading
import time
from collections.abc import Callable

import cv2
import numpy as np

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "rgbd-primesense", "color")
Codec = tuple[Callable[[np.ndarray], bytes], Callable[[bytes], np.ndarray]]


def bindings(quality: int) -> dict[str, Codec]:
    out: dict[str, Codec] = {
        "opencv": (
            lambda f: cv2.imencode(".jpg", cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])[1]
            .tobytes(),
            lambda b: cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)),
    }
    try:
        import imagecodecs
        out["imagecodecs"] = (lambda f: bytes(imagecodecs.jpeg8_encode(f, level=quality, subsampling="420")),
                              lambda b: imagecodecs.jpeg8_decode(b))
    except ImportError:
        print("imagecodecs: not installed")
    try:
        import simplejpeg
        out["simplejpeg"] = (lambda f: simplejpeg.encode_jpeg(f, quality=quality, colorspace="RGB",
                                                              colorsubsampling="420"),
                             lambda b: simplejpeg.decode_jpeg(b, colorspace="RGB"))
    except ImportError:
        print("simplejpeg: not installed")
    try:
        import turbojpeg
        tj = turbojpeg.TurboJPEG()
        out["pyturbojpeg"] = (lambda f: tj.encode(f, quality=quality, pixel_format=turbojpeg.TJPF_RGB,
                                                  jpeg_subsample=turbojpeg.TJSAMP_420),
                              lambda b: tj.decode(b, pixel_format=turbojpeg.TJPF_RGB))
    except (ImportError, RuntimeError, OSError) as exc:
        print(f"pyturbojpeg: unavailable ({str(exc).splitlines()[0]})")
    return out


def best_ms(fn: Callable[[object], object], items: list[object], rounds: int, calls: int = 60) -> float:
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        for i in range(calls):
            fn(items[i % len(items)])
        times.append((time.perf_counter() - start) / calls)
    return 1e3 * min(times)


def spin(seconds: float = 0.4) -> int:
    start, n = time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        n += 1
    return n


def gil_share(fn: Callable[[object], object], item: object, rounds: int) -> float:
    """Fraction of a Python loop's speed kept while another thread calls ``fn`` without pause."""
    shares = []
    for _ in range(rounds):
        base = spin()
        stop = threading.Event()

        def work(stop: threading.Event = stop) -> None:
            while not stop.is_set():
                fn(item)

        thread = threading.Thread(target=work)
        thread.start()
        shared = spin()
        stop.set()
        thread.join()
        shares.append(shared / base)
    return max(shares)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quality", type=int, default=95)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    paths = sorted(glob.glob(os.path.join(DATA, "*.jpg")))
    if not paths:
        raise SystemExit(f"no frames in {DATA}")
    frames = [cv2.cvtColor(cv2.imread(p), cv2.COLOR_BGR2RGB) for p in paths]
    cv2.setNumThreads(1)
    try:
        with open("/proc/pressure/cpu") as fh:
            print("cpu pressure:", fh.readline().strip())
    except OSError:
        pass
    print(f"{len(frames)} PrimeSense frames 640x480, quality {args.quality}, 4:2:0, best of {args.rounds} rounds")
    print(f"{'binding':12s} {'ratio':>6s} {'PSNR dB':>8s} {'enc ms':>7s} {'dec ms':>7s} {'GIL kept enc':>13s} "
          f"{'dec':>5s}")
    for name, (enc, dec) in bindings(args.quality).items():
        data = [enc(f) for f in frames]
        psnr = float(np.mean([cv2.PSNR(f, dec(b)) for f, b in zip(frames, data, strict=True)]))
        ratio = sum(f.nbytes for f in frames) / sum(len(b) for b in data)
        enc_ms = best_ms(enc, list(frames), args.rounds)  # type: ignore[arg-type]
        dec_ms = best_ms(dec, list(data), args.rounds)  # type: ignore[arg-type]
        g_enc = gil_share(enc, frames[0], args.rounds)  # type: ignore[arg-type]
        g_dec = gil_share(dec, data[0], args.rounds)  # type: ignore[arg-type]
        print(f"{name:12s} {ratio:5.1f}x {psnr:8.2f} {enc_ms:7.2f} {dec_ms:7.2f} {g_enc:13.2f} {g_dec:5.2f}")


if __name__ == "__main__":
    main()
