#!/usr/bin/env bash
# System packages uwlpd needs: libusb-1.0-0, which `import open3d` loads.
# With --browser also chromium, which the browser tests and tools/site_screenshots.py drive
# through Playwright (`make test` asks for it; `make demo` does not).
# Installed with apt when it is there and we may use it; otherwise we say what to install.
set -euo pipefail
BROWSER=0
for arg in "$@"; do
  case "$arg" in
    --browser) BROWSER=1 ;;
    *) echo "usage: $0 [--browser]" >&2; exit 2 ;;
  esac
done

WANT=()
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then WANT+=(libusb-1.0-0); fi
if [ "$BROWSER" -eq 1 ] && ! command -v chromium >/dev/null 2>&1; then WANT+=(chromium); fi
if [ "${#WANT[@]}" -eq 0 ]; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
      echo "uwlpd needs the system package(s) ${WANT[*]}; run as root: apt-get install ${WANT[*]}" >&2
      exit 1
    fi
  fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${WANT[@]}" >/dev/null
  exit 0
fi
echo "uwlpd needs ${WANT[*]} and found no apt-get here." >&2
echo "Install libusb-1.0 (for open3d; dnf install libusbx, brew install libusb, ...) and, for the browser" >&2
echo "tests, chromium with your package manager, then rerun. Browser tests skip where chromium is missing." >&2
exit 1
