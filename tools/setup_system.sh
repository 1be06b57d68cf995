#!/usr/bin/env bash
# System packages uwlpd needs: libusb-1.0-0, which `import open3d` loads.
# Installed with apt when it is there and we may use it; otherwise we say what to install.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
      echo "uwlpd needs the system library libusb-1.0-0 (for open3d); run as root: apt-get install libusb-1.0-0" >&2
      exit 1
    fi
  fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null
  exit 0
fi
echo "uwlpd needs the system library libusb-1.0 (for open3d) and found no apt-get here." >&2
echo "Install it with your package manager (dnf install libusbx, brew install libusb, ...), then rerun." >&2
exit 1
