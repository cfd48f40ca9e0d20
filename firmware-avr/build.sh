#!/usr/bin/env bash
# Build the Arduino Uno firmware and check it fits (`build.sh` for the rig's
# gains, `build.sh VARIANT` for a flashable row of variants.toml, e.g.
# `build.sh startup-quiet-integer`): flash ≤ 31.5 KB (the Uno's
# bootloader keeps 0.5 KB of the 32 KB), static RAM (.data + .bss) ≤ 1.5 KB of
# the 2 KB, leaving the rest to the stack.
#
# Needs Debian's rustc-web, cargo-web, rust-web-src and gcc-avr, avr-libc,
# binutils-avr (the README lists the apt line), or a rustup nightly with
# rust-src (set CARGO=cargo and drop the rustc line in .cargo/config.toml).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"
cargo_bin=${CARGO_AVR:-/usr/bin/cargo}
if ! command -v "$cargo_bin" >/dev/null; then
  echo "firmware build: $cargo_bin not found; install rustc-web cargo-web rust-web-src (see README)" >&2
  exit 2
fi
# rustup's proxies set RUSTC/RUSTUP_TOOLCHAIN for child processes; the AVR
# build must use the compiler that matches the library source it builds.
# `build.sh VARIANT [cargo args]`: a row of variants.toml, if it may be
# flashed (it starts as flashed and carries no must-fail fault); without
# one, the rig's own gains as FIRMWARE_* say (the `startup` row by default).
variant_env=()
if [ $# -gt 0 ] && [[ "$1" != -* ]]; then
  source "$here/variants.sh"
  row=$(rows | awk -F'|' -v n="$1" '$1 == n')
  [ -n "$row" ] || { echo "firmware build: $1: no such row in firmware-avr/variants.toml (names: $(rows | cut -d'|' -f1 | tr '\n' ' '))" >&2; exit 2; }
  IFS='|' read -r name gains start arith mutation <<< "$row"
  if [ "$start" = running ] || [ -n "$mutation" ]; then
    echo "firmware build: $name is a processor-in-the-loop build (start = $start${mutation:+, mutation $mutation}) and must never be flashed; build it with build-pil.sh" >&2
    exit 2
  fi
  variant_build "$name" "$gains" "$start" "$arith" "$mutation" || exit 2
  shift
  set -- ${variant_features:+--features "$variant_features"} "$@"
  echo "firmware build: $name ($gains, $start, $arith)"
fi
env -u RUSTC -u RUSTUP_TOOLCHAIN -u RUSTDOC -u CARGO "${variant_env[@]}" "$cargo_bin" build --release "$@"
elf="$here/target/avr-none/release/firmware-avr.elf"
[ -f "$elf" ] || { echo "firmware build: $elf was not produced" >&2; exit 1; }

read -r text data bss _ < <(avr-size "$elf" | awk 'NR==2 {print $1, $2, $3, $4}')
flash=$((text + data))
ram=$((data + bss))
flash_budget=$((31 * 1024 + 512))
ram_budget=1536
avr-size "$elf"
awk -v f="$flash" -v fb="$flash_budget" -v r="$ram" -v rb="$ram_budget" 'BEGIN {
  printf "flash: %d bytes of %d (%.1f %%)\nstatic RAM: %d bytes of %d (%.1f %%)\n", f, fb, 100 * f / fb, r, rb, 100 * r / rb }'
fail=0
if [ "$flash" -gt "$flash_budget" ]; then echo "FAIL: flash over budget" >&2; fail=1; fi
if [ "$ram" -gt "$ram_budget" ]; then echo "FAIL: static RAM over budget" >&2; fail=1; fi
exit $fail
