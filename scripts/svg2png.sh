#!/usr/bin/env bash
# Renders SVG figures to PNG with headless Chromium, to look at them: svg2png.sh OUT_DIR FILE.svg...
set -euo pipefail
out="$1"; shift
mkdir -p "$out"
ud="$(mktemp -d)"
trap 'rm -rf "$ud"' EXIT
for svg in "$@"; do
  read -r w h < <(sed -n 's/^<svg width="\([0-9]*\)" height="\([0-9]*\)".*/\1 \2/p' "$svg" | head -1)
  png="$out/$(basename "${svg%.svg}").png"
  chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$ud" --hide-scrollbars --window-size="$w,$h" \
    --screenshot="$png" "file://$(realpath "$svg")" >/dev/null 2>&1
  echo "$png"
done
