#!/usr/bin/env bash
# Installs what mecbench needs on a fresh machine, once: libtorch 2.13.0 from PyPI's torch wheel
# into a per-user cache (shared by every clone), linked into the project as .libtorch, where
# .cargo/config.toml points cargo. Safe to run again: it does nothing when all is in place.
set -euo pipefail
cd "$(dirname "$0")/.."

TORCH_VERSION=2.13.0
CACHE="${MECBENCH_CACHE:-$HOME/.cache/mecbench}"
DEST="$CACHE/libtorch-$TORCH_VERSION"

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is missing: install the Rust toolchain (rustup) first" >&2
  exit 1
fi

if [ ! -f "$DEST/torch/lib/libtorch_cpu.so" ]; then
  echo "setup: installing libtorch $TORCH_VERSION (PyPI torch wheel, about 4.7 GB) into $DEST"
  PY=$(command -v python3 || command -v python || true)
  if [ -z "$PY" ]; then
    echo "setup: python3 with pip is needed to fetch the torch wheel" >&2
    exit 1
  fi
  if ! "$PY" -m pip --version >/dev/null 2>&1; then
    "$PY" -m ensurepip --upgrade >/dev/null 2>&1 || {
      apt-get update -qq && apt-get install -y -qq python3-pip
    }
  fi
  mkdir -p "$CACHE"
  rm -rf "$DEST.partial"
  "$PY" -m pip install --quiet --no-cache-dir --disable-pip-version-check \
    --target "$DEST.partial" "torch==$TORCH_VERSION"
  rm -rf "$DEST"
  mv "$DEST.partial" "$DEST"
fi

if [ "$(readlink .libtorch 2>/dev/null || true)" != "$DEST" ]; then
  rm -rf .libtorch
  ln -s "$DEST" .libtorch
fi
echo "setup: libtorch $TORCH_VERSION at .libtorch -> $DEST"
