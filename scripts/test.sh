#!/usr/bin/env bash
# The whole softrod test suite: installs what it needs (scripts/setup.sh), checks format and lints, builds
# the workspace once in the release profile, runs the Rust tests (nextest if present) and the Python tests.
# Set SOFTROD_SKIP_LINT=1 to skip `cargo fmt --check` and clippy during local iteration.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
"$root/scripts/setup.sh"

if [ "${SOFTROD_SKIP_LINT:-0}" != "1" ]; then
  echo "== cargo fmt --check"
  cargo fmt --all -- --check
  echo "== cargo clippy (release profile, -D warnings)"
  cargo clippy --release --workspace --all-targets -- -D warnings
fi

echo "== cargo build (release)"
cargo build --release --workspace --all-targets
# The Python protocol tests start softrod-server --test-task: the binary they run needs the feature. They run a
# copy of it, because the wheel test (maturin) rebuilds target/release/softrod-server without the feature.
cargo build --release -p softrod-server --features test-task
release_dir="${CARGO_TARGET_DIR:-$root/target}/release"
mkdir -p "$release_dir/test-task"
cp "$release_dir/softrod-server" "$release_dir/test-task/softrod-server"

echo "== Rust tests"
if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --release --workspace --no-fail-fast
else
  cargo test --release --workspace --no-fail-fast
fi

if [ -d "$root/tests/python" ] && [ -x "$root/.venv/bin/python" ]; then
  echo "== Python tests"
  export SOFTROD_TARGET_DIR="$release_dir"
  export SOFTROD_SERVER="$release_dir/test-task/softrod-server"
  "$root/.venv/bin/python" -m pytest -q "$root/tests/python"
fi
