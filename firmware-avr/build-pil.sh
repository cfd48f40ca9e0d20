#!/usr/bin/env bash
# Builds every firmware variant of firmware-avr/variants.toml (the one table
# of builds: design, start mode, arithmetic, must-fail mutation) into
# firmware-avr/target/pil/<name>.elf for the processor-in-the-loop runs
# (docs/pil.md). All are built in the one target folder every firmware build
# shares, so core is built once. Same toolchain as build.sh (Debian's cargo,
# -Zbuild-std).
#
#   firmware-avr/build-pil.sh            # every row
#   firmware-avr/build-pil.sh NAME...    # those rows only
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"
cargo_bin=${CARGO_AVR:-/usr/bin/cargo}
out="$here/target/pil"
mkdir -p "$out"

source "$here/variants.sh"

build() { # name gains start arithmetic mutation
  local name=$1 gains=$2 start=$3 arith=$4 mutation=$5
  variant_build "$@" || exit 2
  local elf="$here/target/avr-none/release/firmware-avr.elf"
  rm -f "$elf"
  local status
  set +e
  env -u RUSTC -u RUSTUP_TOOLCHAIN -u RUSTDOC -u CARGO "${variant_env[@]}" \
    "$cargo_bin" build --release ${variant_features:+--features "$variant_features"} 2>&1 | grep -v '^\s*Compiling'
  status=${PIPESTATUS[0]}
  set -e
  [ "$status" -eq 0 ] || { echo "build-pil: $name: cargo build failed (exit $status)" >&2; exit 1; }
  [ -f "$elf" ] || { echo "build-pil: $name: $elf was not produced" >&2; exit 1; }
  cp "$elf" "$out/$name.elf"
  echo "build-pil: $out/$name.elf ($gains, $start, $arith${mutation:+, mutation $mutation})"
}

wanted=("$@")
found=0
while IFS='|' read -r name gains start arith mutation; do
  if [ ${#wanted[@]} -gt 0 ] && [[ ! " ${wanted[*]} " == *" $name "* ]]; then continue; fi
  build "$name" "$gains" "$start" "$arith" "$mutation"
  found=$((found + 1))
done < <(rows)
[ "$found" -gt 0 ] || { echo "build-pil: no variant built (names: ${wanted[*]:-all})" >&2; exit 2; }
