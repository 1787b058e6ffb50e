#!/usr/bin/env bash
# The main job: set up, build, and run the greedy-baseline suite (a few minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --bin bench
./target/release/bench run benchmarks/greedy.yaml "$@"
