#!/usr/bin/env bash
# Runs the firmware in simavr and checks its serial log with the host parser.
#
# Builds two simulation variants of the firmware (cargo features, see
# Cargo.toml) into target/sim:
#   homing  : `sim`                 the real start-up (Homing; no encoder edges
#                                   and an open switch, so it stays in Homing)
#   running : `sim,bench-running`   starts in Running on synthetic counts, to
#                                   measure the balancing step
#   encode  : `sim,bench-running,bench-encode-cycles`  the same, with each
#                                   record's step_cycles carrying the previous
#                                   record's encoding; held to ENCODE_MAX_CYCLES
#                                   (default 1500, Step 13's budget; 1 376
#                                   measured with the CRC table in flash,
#                                   docs/firmware.md)
# Each halts by itself after FIRMWARE_SIM_CYCLES control cycles (default 1500
# = 3 s of simulated time): motor off, UART drained, sleep with interrupts
# disabled, which ends simavr. A wall-clock timeout (SIMAVR_TIMEOUT_S, default
# 120 s) only guards against a hang. simavr prints the UART on stderr with
# ANSI colour codes and a '.' for each '\n'; both are stripped, then
# `replay-check` (replay-cli/src/bin) parses every line and prints the step
# cycles per mode. Logs: target/sim/{homing,running,encode}.log.
#
# Needs simavr (Debian package simavr), the AVR toolchain of build.sh, and
# the host cargo for replay-check.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
cd "$here"
cargo_avr=${CARGO_AVR:-/usr/bin/cargo}
cargo_host=${CARGO_HOST:-cargo}
timeout_s=${SIMAVR_TIMEOUT_S:-120}
cycles=${FIRMWARE_SIM_CYCLES:-1500}
export FIRMWARE_SIM_CYCLES=$cycles
command -v simavr >/dev/null || { echo "simavr-smoke: simavr not found (apt-get install simavr)" >&2; exit 2; }
out="$here/target/sim"
mkdir -p "$out"

# One target folder for every firmware build (build.sh, build-pil.sh): core
# is built once; each variant's ELF is copied out.
build() { # name features
  env -u RUSTC -u RUSTUP_TOOLCHAIN -u RUSTDOC -u CARGO \
    "$cargo_avr" build --release --features "$2" 2>&1 | grep -v '^\s*Compiling' || true
  cp "$here/target/avr-none/release/firmware-avr.elf" "$out/$1.elf"
}
build homing sim
build running sim,bench-running
build encode sim,bench-running,bench-encode-cycles

# The host parser, built once.
(cd "$root" && "$cargo_host" build -q --release --workspace --bins)
check="$root/target/release/replay-check"

status=0
for name in homing running encode; do
  echo "==== simavr: $name ($cycles cycles) ===="
  set +e
  timeout "$timeout_s" simavr -m atmega328p -f 16000000 "$out/$name.elf" 2>"$out/$name.raw" >"$out/$name.simavr-stdout"
  rc=$?
  set -e
  if [ $rc -ne 0 ]; then
    echo "simavr-smoke: simavr exited with $rc for $name (124: the firmware did not halt within ${timeout_s} s)" >&2
    status=1
  fi
  # Colour codes off; simavr's '.' that stands for the line feed off.
  sed -e 's/\x1b\[[0-9;]*m//g' -e 's/\(\*[0-9A-F][0-9A-F]\)\.$/\1/' "$out/$name.raw" >"$out/$name.log"
  case $name in
    homing) want=(--mode H) ;;
    running) want=(--mode R) ;;
    encode) want=(--mode R --max-cycles "${ENCODE_MAX_CYCLES:-1500}") ;;
  esac
  if ! "$check" "$out/$name.log" --min-records $((cycles - 5)) "${want[@]}"; then
    status=1
  fi
done
if [ $status -eq 0 ]; then echo "simavr-smoke: OK"; else echo "simavr-smoke: FAIL" >&2; fi
exit $status
