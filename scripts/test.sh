#!/usr/bin/env bash
# The test job (what CI runs): set up, check formatting and lints, run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
# The plugin author's job first, before libtorch is set up: the example plugin crate builds and
# passes its tests cold with no libtorch (scripts/plugin-test.sh).
bash scripts/plugin-test.sh
# The Python package (python/, issue 21: its own cargo workspace, no libtorch): its lints, the
# wheel built by maturin in a venv, and the conformance tests (scripts/python-test.sh).
bash scripts/python-test.sh
bash scripts/setup.sh
# The report's browser test opens report.html in headless Chromium: install it, and make the
# test fail (not skip) when no browser is there.
if [ -z "${MECBENCH_CHROMIUM:-}" ]; then
  bash scripts/setup-browser.sh
fi
export MECBENCH_BROWSER_TEST=required
# The Slurm test (tests/slurm.rs) installs and starts a one-node Slurm; it must run, not skip.
export MECBENCH_SLURM_TEST=required
cargo fmt --all -- --check
# No import circle between the modules of a crate, nor between the crates (issue 35).
python3 scripts/import-cycles.py --self-test
python3 scripts/import-cycles.py
cargo clippy --workspace --all-targets --release -- -D warnings
# Every public item's docs build without a warning (broken links included).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release --quiet
# No declared dependency goes unused (cargo-machete, installed once from crates.io).
if ! command -v cargo-machete >/dev/null 2>&1; then
  cargo install --locked --quiet cargo-machete@0.9.1
fi
cargo machete
cargo test --workspace --release
# Regression check: the smoke suite against its committed baseline (baselines/smoke.json).
smoke_dir="$(mktemp -d)"
trap 'rm -rf "$smoke_dir"' EXIT
cargo run --release --quiet --bin bench -- run benchmarks/smoke.yaml --out "$smoke_dir/run" --quiet >/dev/null
# On GitHub Actions the verdict and the table (WORSE rows first) also go to the job's summary page.
if [ -n "${GITHUB_STEP_SUMMARY:-}" ]; then
  cargo run --release --quiet --bin bench -- compare "$smoke_dir/run" baselines/smoke.json --summary "$GITHUB_STEP_SUMMARY"
else
  cargo run --release --quiet --bin bench -- compare "$smoke_dir/run" baselines/smoke.json
fi
