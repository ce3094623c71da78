#!/usr/bin/env bash
# Runs every test of softtouch on a fresh machine: installs what it needs first.
# Usage: bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }
logs="$(mktemp -d)"
trap 'rm -rf "$logs"' EXIT

step "toolchain: rustfmt, clippy, the thumbv7em-none-eabihf target"
rustup component add rustfmt clippy >/dev/null 2>&1 || true
rustup target add thumbv7em-none-eabihf

step "format and lints"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release -- -D warnings

step "core builds for the motor-drive MCU (thumbv7em-none-eabihf)"
cargo build -p softtouch-core --release --target thumbv7em-none-eabihf
cargo build -p softtouch-core --release --target thumbv7em-none-eabihf --features serde

step "Rust tests (release build, shared with the benchmarks)"
cargo test --workspace --release 2>&1 | tee "$logs/rust.log"

step "firmware: the f32 core in closed loop on an STM32F405 under QEMU (panic-never link check, instruction counts)"
bash firmware/run.sh

step "Python bindings: pip install ./python[test] in a fresh venv, pytest (notebook, Dask, a real CLI log), stubtest"
target="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release -p softtouch-cli
# share the release build of the Rust crates with the extension build
CARGO_TARGET_DIR="$target" SOFTTOUCH_CLI="$target/release/softtouch" bash scripts/test_python.sh 2>&1 | tee "$logs/python.log"

step "fuzzing, a short run of each target (nightly, cargo-fuzz)"
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
# corpora in temp dirs, so the run leaves the repository as it was
step_corpus="$(mktemp -d)"
parse_corpus="$(mktemp -d)"
cp fuzz/corpus/parse_inputs/* "$parse_corpus/"
(cd fuzz && cargo +nightly fuzz run control_step "$step_corpus" -- -max_total_time=20 \
  && cargo +nightly fuzz run parse_inputs "$parse_corpus" -- -max_total_time=20)
rm -rf "$step_corpus" "$parse_corpus"

# Every step above stops the script on failure, so reaching here means none failed.
rust=$(grep -Eo 'test result: ok\. [0-9]+ passed' "$logs/rust.log" | awk '{s += $4} END {print s + 0}')
python=$(grep -Eo '^[0-9]+ passed' "$logs/python.log" | tail -n 1 | awk '{print $1 + 0}')
printf '\nRust %s, Python %s; firmware touches and fuzz runs passed\n' "$rust" "$python"
echo "tests: $((rust + python)) passed, 0 failed"
