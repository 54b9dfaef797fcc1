#!/usr/bin/env bash
# The main job on its embedded default: builds softrod and runs the thesis rod demo
# (later: the environment server on tcp/127.0.0.1:7447). Extra arguments go to the command.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
exec cargo run --release -q -p softrod-baselines -- demo "$@"
