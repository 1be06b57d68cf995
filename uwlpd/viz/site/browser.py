"""A headless Chromium for looking at a site: the system ``chromium`` driven by Playwright.

Used by the browser tests and ``tools/site_screenshots.py``; the site itself needs neither.
Playwright's own browser download is not used: it drives the ``chromium`` found on ``PATH``
(Debian's package; ``tools/setup_system.sh --browser`` installs it).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from uwlpd.errors import MissingDependencyError, require

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
"""Executables tried, in order."""


def chromium_path() -> str:
    """The system Chromium's executable.

    Raises:
        MissingDependencyError: none on ``PATH`` (the message says how to install it).
    """
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    raise MissingDependencyError("no chromium on PATH; install it with: bash tools/setup_system.sh --browser "
                                 "(apt-get install chromium)")


@contextmanager
def headless_chromium() -> Iterator[Any]:
    """A launched headless Chromium (a Playwright ``Browser``), closed at the end.

    Raises:
        MissingDependencyError: Playwright (the ``browser`` extra) or chromium is missing.
    """
    sync_api: Any = require("playwright.sync_api", "browser")
    executable = chromium_path()
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, headless=True)
        try:
            yield browser
        finally:
            browser.close()
