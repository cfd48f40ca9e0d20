#!/usr/bin/env bash
# The firmware variants the processor-in-the-loop runs use (docs/pil.md),
# copied to firmware-avr/target/pil/ (built in the one target folder every
# firmware build shares, so core is built once):
#   startup.elf     the firmware as flashed (starts in Homing)
#   balance.elf     `start-running`: starts in Running, for balance scenarios
#   wrong-sign.elf  `start-running` with K negated: the PIL suite must catch it
#   swingup.elf     `swing-up`: as flashed, with the seed's swing-up
#                   (model/rigs/seed/gains-swingup.toml) instead of a hand
#   swingup-flipped.elf, swingup-low.elf  the same with the energy gain's
#                   sign flipped / the energy target 30 % low: the PIL suite
#                   must catch both
#   quiet.elf       `start-running` with the tuned gains
#                   (model/rigs/seed/gains-quiet.toml, `twin tune`)
#   quiet-integer.elf  the same K on the integer law
#                   (gains-quiet-integer.toml: [balance] arithmetic = "integer")
#   quiet-1khz.elf  the same for the 1 kHz loop (gains-quiet-1khz.toml,
#                   `twin tune --period 0.001`: the loop runs at 1 ms)
#   quiet-lqi.elf   `start-running` with the integral action and the
#                   dead-band feed-forward (gains-quiet-lqi.toml)
#   quiet-lqi-integer.elf  the same design on the integer law
#                   (gains-quiet-lqi-integer.toml)
#   startup-observer.elf  as flashed, balancing with the Kalman filter,
#                   the integral and the dead band (gains-quiet-observer.toml):
#                   the filter starts at the catch, as on the rig
#   startup-quiet.elf  as flashed, with the integral and the dead band,
#                   caught with the builder's gains and handed over
#                   (gains-quiet-lqi-catch.toml, [balance.catch])
#   startup-quiet-integer.elf  the same design and catch on the integer law
#                   (gains-quiet-lqi-catch-integer.toml)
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
build quiet start-running FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet.toml"
build quiet-integer start-running FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-integer.toml"
build quiet-1khz start-running FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-1khz.toml"
build quiet-lqi start-running FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-lqi.toml"
build quiet-lqi-integer start-running FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-lqi-integer.toml"
build startup-observer "" FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-observer.toml"
build startup-quiet "" FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-lqi-catch.toml"
build startup-quiet-integer "" FIRMWARE_GAINS="$here/../model/rigs/seed/gains-quiet-lqi-catch-integer.toml"
# K with every sign flipped, stamped for the same rig.
neg="$out/wrong-sign-gains.toml"
awk '/^k = \[/ { line = $0; sub(/^k = \[/, "", line); sub(/\].*$/, "", line); n = split(line, v, ", ");
       s = "k = ["; for (i = 1; i <= n; i++) { s = s (i > 1 ? ", " : "") (-v[i]) } print s "]"; next } { print }' \
  "$here/../model/rigs/seed/gains.toml" > "$neg"
grep -q '^k = \[-9' "$neg" || { echo "build-pil: could not negate K in $neg" >&2; exit 1; }
build wrong-sign start-running FIRMWARE_GAINS="$neg"
# The swing-up firmware, and two wrong ones made from its gains file.
swing="$here/../model/rigs/seed/gains-swingup.toml"
build swingup swing-up FIRMWARE_GAINS="$swing"
flipped="$out/swingup-flipped-gains.toml"
awk '/^energy_gain_m_s = / { print "energy_gain_m_s = " (-$3); next } { print }' "$swing" > "$flipped"
grep -q '^energy_gain_m_s = -' "$flipped" || { echo "build-pil: could not flip the energy gain in $flipped" >&2; exit 1; }
build swingup-flipped swing-up FIRMWARE_GAINS="$flipped"
low="$out/swingup-low-gains.toml"
awk '/^energy_target = / { print "energy_target = " (0.7 * $3); next } { print }' "$swing" > "$low"
grep -q '^energy_target = 1.4' "$low" || { echo "build-pil: could not lower the energy target in $low" >&2; exit 1; }
build swingup-low swing-up FIRMWARE_GAINS="$low"
