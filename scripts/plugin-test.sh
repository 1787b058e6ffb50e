#!/usr/bin/env bash
# The plugin author's job: builds and tests, cold (one fresh target folder) and with no libtorch
# anywhere in reach,
#   1. the example plugin crate `plugins/random-order` (a scheduler needs only `mecbench-sdk`),
#   2. `mecbench-kernels` (the CPU kernels and the CPU backend of `mecbench-backend`'s
#      interface, which a learning learner trains with),
#   3. the learning learner that `bench new learner NAME --template reinforce` writes
#      (src/cli/templates/reinforce*), instantiated into a temporary copy of the workspace as
#      `bench new` fills it in (this script runs before libtorch is set up, so it cannot run
#      `bench`, which links libtorch); its own test trains it to a stated optimum.
# Each fails if torch-sys is in the crate's dependency graph, and LIBTORCH points at a folder
# that does not exist, so a tch build would fail too. Prints each crate's cold build-and-test
# time. Run by .ci/run (scripts/test.sh) before the libtorch setup.
#
# With an argument, `bash scripts/plugin-test.sh mecbench-<yours>`, it checks that crate alone.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "plugin-test: cargo is missing: install the Rust toolchain (rustup) first" >&2
  exit 1
fi

target="$(mktemp -d)"
copy="$(mktemp -d)"
trap 'rm -rf "$target" "$copy"' EXIT

# check_cold CRATE [CARGO_ARGS...]: no torch-sys in CRATE's graph, then its tests, cold.
check_cold() {
  local crate="$1"
  shift
  local tree
  tree=$(cargo tree "$@" -p "$crate" -e normal,build,dev --prefix none)
  if grep -q '^torch-sys ' <<<"$tree"; then
    echo "plugin-test: $crate depends on torch-sys: a plugin crate must not need libtorch" >&2
    cargo tree "$@" -p "$crate" -e normal,build,dev -i torch-sys >&2 || true
    exit 1
  fi
  local crates start end
  crates=$(sed 's/ (\*)$//' <<<"$tree" | sort -u | wc -l)
  start=$(date +%s)
  CARGO_TARGET_DIR="$target" LIBTORCH=/nonexistent/libtorch cargo test "$@" -p "$crate"
  end=$(date +%s)
  echo "plugin-test: $crate built and tested cold without libtorch in $((end - start)) s ($crates crates)"
}

if [ $# -gt 0 ]; then
  check_cold "$1" --locked
  exit 0
fi

total_start=$(date +%s)
check_cold mecbench-random-order --locked
check_cold mecbench-kernels --locked

# The reinforce template as `bench new learner template-reinforce --template reinforce` writes
# it (src/cli/new.rs `fill`: __NAME__ the tag, __Type__ the type, __ident__ the crate), in a
# copy of the files git tracks or would track. The copy's lock file gains the new crate; every
# other entry stays as locked.
git ls-files -z --cached --others --exclude-standard | while IFS= read -r -d '' f; do
  if [ -f "$f" ]; then
    mkdir -p "$copy/$(dirname "$f")"
    cp "$f" "$copy/$f"
  fi
done
fill() {
  sed -e 's/__ident__/mecbench_template_reinforce/g' -e 's/__NAME__/template-reinforce/g' \
    -e 's/__Type__/TemplateReinforce/g' "$1"
}
mkdir -p "$copy/plugins/template-reinforce/src"
fill src/cli/templates/reinforce.manifest.toml >"$copy/plugins/template-reinforce/Cargo.toml"
fill src/cli/templates/reinforce.rs >"$copy/plugins/template-reinforce/src/lib.rs"
(cd "$copy" && check_cold mecbench-template-reinforce)
total_end=$(date +%s)
echo "plugin-test: all three cold without libtorch in $((total_end - total_start)) s"
