# mecbench CI for GitHub Actions: the same job as `.ci/run` (scripts/test.sh: the plugin-only
# build without libtorch, fmt, clippy, docs, unused dependencies, every test, the Slurm test and
# the smoke suite's baseline gate), on Debian, where the scripts install what they need with
# apt-get. libtorch (PyPI's torch wheel, about 4.7 GB) is cached across runs in
# ~/.cache/mecbench, the folder scripts/setup.sh installs it into (MECBENCH_CACHE moves it).
# The gate's verdict and table (WORSE rows first) go to the job's summary page: scripts/test.sh
# passes `--summary "$GITHUB_STEP_SUMMARY"` to `bench compare` when GitHub sets that variable.
# tests/gate.rs checks that this file runs `bash .ci/run` and caches setup.sh's libtorch folder.
name: ci

on:
  push:
    branches: [main]
  pull_request:

jobs:
  test:
    runs-on: ubuntu-latest
    container: rust:1-bookworm
    timeout-minutes: 90
    env:
      MECBENCH_CACHE: /github/home/.cache/mecbench
      CARGO_TERM_COLOR: always
    steps:
      - uses: actions/checkout@v4
      - name: Python and pip (for the torch wheel)
        run: apt-get update -qq && apt-get install -y -qq python3 python3-pip
      - name: rustfmt and clippy
        run: rustup component add rustfmt clippy
      - name: Cache libtorch
        uses: actions/cache@v4
        with:
          path: /github/home/.cache/mecbench
          key: libtorch-2.13.0-${{ runner.os }}
      - name: Cache cargo
        uses: actions/cache@v4
        with:
          path: |
            /usr/local/cargo/registry
            /usr/local/cargo/bin
            target
          key: cargo-${{ runner.os }}-${{ hashFiles('Cargo.lock') }}
          restore-keys: cargo-${{ runner.os }}-
      # The smoke gate's markdown lands in $GITHUB_STEP_SUMMARY from this step (scripts/test.sh).
      - name: Tests and the baseline gate (what .ci/run runs), its summary on the job page
        run: bash .ci/run
