#!/usr/bin/env bash
# Builds the firmware (release, panic-never: a link error if any panicking branch is
# left), runs touch1 and touch3 on QEMU's netduinoplus2 (STM32F405, Cortex-M4F) with
# -icount shift=0, and prints their instruction counts, flash and RAM use, and the
# soft-float / libm trig calls found in the disassembly. Exits non-zero if a binary
# fails (force not settled, a fault, a bad calibration) or if the control step calls
# f64 soft-float or libm trigonometry.
#
# touch1_momentum / touch3_momentum are touch1 / touch3 with the generalized-momentum
# observer (Estimator::Momentum) instead of eq. 5.
#
# touch1_adaptive / touch3_adaptive are the same touches with the adaptive contact loop
# (ForceLaw::Adaptive). KNOWN_FAIL lists binaries whose touch is known not to settle
# (README, "Adaptive law on the 3-DOF arm"; empty since touch3_adaptive settles): each
# still has to run to its end check (no crash, no timeout, its step_instructions lines
# printed, the same soft-float / trig check) and fail exactly that check (exit 1, "did
# not settle"); if one settles, run.sh fails, so that the list is shortened.
set -euo pipefail
KNOWN_FAIL=" "
cd "$(dirname "$0")"

rustup target add thumbv7em-none-eabihf >/dev/null 2>&1 || rustup target add thumbv7em-none-eabihf
rustup component add llvm-tools >/dev/null 2>&1 || rustup component add llvm-tools
need=()
command -v qemu-system-arm >/dev/null 2>&1 || need+=(qemu-system-arm)
command -v python3 >/dev/null 2>&1 || need+=(python3)
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y "${need[@]}"
fi

host=$(rustc -vV | sed -n 's/^host: //p')
tools="$(rustc --print sysroot)/lib/rustlib/$host/bin"
size="$tools/llvm-size"
objdump="$tools/llvm-objdump"

cargo build --release --locked --features panic-never

fail=0
for bin in touch1 touch3 touch1_adaptive touch3_adaptive touch1_momentum touch3_momentum; do
  elf="${CARGO_TARGET_DIR:-target}/thumbv7em-none-eabihf/release/$bin"
  echo "== $bin"
  set +e
  out=$(timeout 300 qemu-system-arm -machine netduinoplus2 -icount shift=0 -nographic \
    -semihosting-config enable=on,target=native -kernel "$elf")
  rc=$?
  set -e
  echo "$out"
  if [[ "$KNOWN_FAIL" == *" $bin "* ]]; then
    if [ $rc -eq 1 ] && grep -q '^FAIL: the contact torque did not settle' <<<"$out" \
      && grep -q '^step_instructions ' <<<"$out"; then
      echo "KNOWN FAIL: $bin did not settle (README, \"Adaptive law on the 3-DOF arm\")"
    elif [ $rc -eq 0 ]; then
      echo "FAIL: $bin settled: take it off KNOWN_FAIL in run.sh and update the README"
      fail=1
    else
      echo "FAIL: $bin exited with $rc (not the known settle failure)"
      fail=1
    fi
  elif [ $rc -ne 0 ]; then
    echo "FAIL: $bin exited with $rc"
    fail=1
  fi
  # Flash: everything loaded from flash (vector table, code, constants, .data's image).
  # RAM: .data + .bss + .uninit, plus the peak stack the firmware measured (painted).
  read -r flash static_ram < <("$size" -A "$elf" | awk '
    $1==".vector_table"||$1==".text"||$1==".rodata" {f+=$2}
    $1==".data" {f+=$2; r+=$2}
    $1==".bss"||$1==".uninit" {r+=$2}
    END {print f+0, r+0}')
  stack=$(sed -n 's/^stack_peak_bytes=\([0-9]*\).*/\1/p' <<<"$out")
  echo "flash_bytes=$flash ram_bytes=$((static_ram + ${stack:-0})) (static $static_ram + stack peak ${stack:-?})"
  checks=$(python3 scripts/disasm_check.py "$objdump" "$elf")
  echo "$checks"
  if ! grep -q '^softfloat_f64_calls=0 libm_trig_calls=0 scope=control_step' <<<"$checks"; then
    echo "FAIL: $bin: the control step calls f64 soft-float or libm trigonometry"
    fail=1
  fi
done
exit $fail
