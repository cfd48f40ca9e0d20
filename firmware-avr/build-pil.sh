#!/usr/bin/env bash
# The firmware variants the processor-in-the-loop runs use (docs/pil.md),
# copied to firmware-avr/target/pil/ (built in the one target folder every
# firmware build shares, so core is built once):
#   startup.elf     the firmware as flashed (starts in Homing)
#   balance.elf     `start-running`: starts in Running, for balance scenarios
#   wrong-sign.elf  `start-running` with K negated: the PIL suite must catch it
# Same toolchain as build.sh (Debian's cargo, -Zbuild-std).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"
cargo_bin=${CARGO_AVR:-/usr/bin/cargo}
out="$here/target/pil"
mkdir -p "$out"
build() { # name features [env...]
  local name=$1 features=$2; shift 2
  local elf="$here/target/avr-none/release/firmware-avr.elf"
  rm -f "$elf"
  env -u RUSTC -u RUSTUP_TOOLCHAIN -u RUSTDOC -u CARGO "$@" "$cargo_bin" build --release ${features:+--features "$features"} 2>&1 | grep -v '^\s*Compiling' || true
  [ -f "$elf" ] || { echo "build-pil: $name: $elf was not produced" >&2; exit 1; }
  cp "$elf" "$out/$name.elf"
  echo "build-pil: $out/$name.elf"
}
build startup ""
build balance start-running
# K with every sign flipped, stamped for the same rig.
neg="$out/wrong-sign-gains.toml"
awk '/^k = \[/ { line = $0; sub(/^k = \[/, "", line); sub(/\].*$/, "", line); n = split(line, v, ", ");
       s = "k = ["; for (i = 1; i <= n; i++) { s = s (i > 1 ? ", " : "") (-v[i]) } print s "]"; next } { print }' \
  "$here/../model/rigs/seed/gains.toml" > "$neg"
grep -q '^k = \[-9' "$neg" || { echo "build-pil: could not negate K in $neg" >&2; exit 1; }
build wrong-sign start-running FIRMWARE_GAINS="$neg"
