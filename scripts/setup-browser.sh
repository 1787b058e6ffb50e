#!/usr/bin/env bash
# Installs Debian's chromium for the report's browser test (tests/report.rs), once: it does
# nothing when a chromium is already on PATH. Needs root or sudo for apt-get.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
  SUDO=""
elif command -v sudo >/dev/null 2>&1; then
  SUDO="sudo"
else
  echo "setup-browser: chromium is missing and there is no root or sudo to install it with apt-get;" \
       "install Debian's chromium package, or set MECBENCH_CHROMIUM to a Chromium binary" >&2
  exit 1
fi
echo "setup-browser: installing Debian's chromium (for the report's browser test)"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq chromium fonts-dejavu-core fonts-liberation >/dev/null
command -v chromium >/dev/null
