"""Screenshots of the dataset browser for the docs: the index and one trial page.

Builds a demo dataset (4 synthetic trials, 90 frames at 320x240) unless --dataset is given,
its site, and writes ``docs/images/site-index.png`` and ``docs/images/site-trial.png`` with the
system chromium through Playwright (``uwlpd.viz.site.browser``).

    .venv/bin/python tools/site_screenshots.py [--dataset DS] [--trial ID] [--frame K] [--out docs/images]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from uwlpd.demo import run_demo
from uwlpd.viz.site import build_site
from uwlpd.viz.site.browser import headless_chromium


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default=None, help="Dataset to show (default: a fresh demo dataset).")
    parser.add_argument("--trial", default=None, help="Trial page to capture (default: the one with most liquid).")
    parser.add_argument("--frame", type=int, default=None, help="Frame the player shows (default: peak liquid).")
    parser.add_argument("--out", default="docs/images", help="Folder of the PNGs.")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        dataset = args.dataset or run_demo(tmp, trials=4, frames=90, scale=0.5, workers=2).dataset
        report = build_site(dataset, Path(tmp) / "site", workers=2)
        site = report.output
        trial = args.trial or report.trials[min(1, len(report.trials) - 1)]
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with headless_chromium() as browser:
            page = browser.new_page(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
            page.goto((site / "index.html").as_uri())
            page.wait_for_selector("body[data-ready]")
            page.screenshot(path=str(out / "site-index.png"), full_page=True)
            frame = "" if args.frame is None else f"#frame={args.frame}"
            page.goto((site / "trials" / f"{trial}.html").as_uri() + frame)
            page.wait_for_selector("body[data-ready]")
            if args.frame is None:
                page.evaluate("() => { const d = JSON.parse(document.getElementById('site-data').textContent);"
                              " const s = document.getElementById('scrub'); s.value = d.thumb_frame;"
                              " s.dispatchEvent(new Event('input')); }")
            page.screenshot(path=str(out / "site-trial.png"), full_page=True)
    print(f"wrote {out / 'site-index.png'} and {out / 'site-trial.png'}")


if __name__ == "__main__":
    main()
