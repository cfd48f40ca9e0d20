#!/usr/bin/env bash
# Builds the fuzz targets' seed corpora under fuzz/corpus/<target>/ from the
# project's own files and, when it is beside the clone, from the real logs in
# ../shared/data (read at fuzz time, never committed: fuzz/corpus is ignored).
#
# Telemetry seeds come from the firmware itself: when the PIL build of `twin`
# and firmware-avr/target/pil/startup.elf exist (firmware-avr/build-pil.sh,
# `cargo build --release -p twin-cli --features pil`), the start-up scenario is
# run in simavr and its UART log is cut into seeds. Without them those two
# targets start from the example lines of docs/serial-log.md.
#
#   bash fuzz/corpus.sh            # from anywhere in the clone
#   bash fuzz/corpus.sh --own      # the project's own files only, as if
#                                  # ../shared were absent: what the committed
#                                  # corpus (fuzz/seeds/) is grown from, since
#                                  # no ../shared data may be committed
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/fuzz/corpus"
shared="$root/../shared"
if [ "${1:-}" = "--own" ]; then
  shared="/nonexistent"
fi
rm -rf "$out"
# Every target: one per file in fuzz_targets/.
for t in $(cd "$root/fuzz/fuzz_targets" && ls *.rs | sed 's/\.rs$//'); do
  mkdir -p "$out/$t"
done

n=0
seed() { # seed TARGET NAME < bytes
  cat > "$out/$1/$2"
  n=$((n + 1))
}

# Descriptions: every rig's URDF, rig.toml, gains files; every scenario.
for f in "$root"/model/rigs/*/cartpole.urdf; do
  seed urdf "$(basename "$(dirname "$f")").urdf" < "$f"
done
for f in "$root"/model/rigs/*/rig.toml; do
  seed rig_toml "$(basename "$(dirname "$f")").toml" < "$f"
done
for f in "$root"/model/rigs/*/gains*.toml; do
  seed gains_toml "$(basename "$(dirname "$f")")-$(basename "$f")" < "$f"
done
for f in "$root"/scenarios/*.toml "$root"/model/rigs/*/scenarios/*.toml; do
  rel="${f#"$root"/}"
  seed scenario_toml "${rel//\//_}" < "$f"
done

# CSV logs: each shipped mapping with the head of the log it maps.
csv_seeds=0
if [ -d "$shared/data" ]; then
  for m in "$root"/model/rigs/*/logs/*.toml; do
    stem="$(basename "$m" .toml)"
    csv="$(ls "$shared"/data/*/"$stem".csv 2>/dev/null | head -n 1 || true)"
    [ -n "$csv" ] || continue
    { cat "$m"; printf '\0'; head -n 40 "$csv"; } | seed csv_log "$stem-head"
    # A later stretch too (headers once, then data mid-run).
    { cat "$m"; printf '\0'; head -n 1 "$csv"; sed -n '1000,1030p' "$csv"; } | seed csv_log "$stem-mid"
    csv_seeds=$((csv_seeds + 2))
  done
else
  echo "corpus.sh: no ../shared data (absent, or --own): csv_log starts from the mappings alone" >&2
  for m in "$root"/model/rigs/*/logs/*.toml; do
    { cat "$m"; printf '\0'; } | seed csv_log "$(basename "$m" .toml)-mapping"
  done
fi

# Telemetry: the firmware's own UART log when the PIL build is there.
log=""
twin="$root/target/release/twin"
elf="$root/firmware-avr/target/pil/startup.elf"
if [ -x "$twin" ] && [ -f "$elf" ] && "$twin" run --help | grep -q -- '--firmware'; then
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  if (cd "$root" && "$twin" run scenarios/startup-sequence.toml --firmware "$elf" --uart-log "$tmp/uart.log" --quiet >/dev/null 2>&1 || [ -s "$tmp/uart.log" ]); then
    log="$tmp/uart.log"
  fi
fi
if [ -n "$log" ]; then
  # One seed per kind of line: the header, each event, records in each mode.
  # (awk, not grep | head: head closing the pipe early would fail it.)
  head -n 1 "$log" | seed telemetry_line header
  awk '/^E,/ && n++ < 12' "$log" | split -l 1 - "$out/telemetry_line/event-"
  for mode in H B C S L R; do
    awk -v m="$mode" '$0 ~ ("^D,[0-9a-f]*,[0-9a-f]*," m ",") && n++ < 2' "$log" | split -l 1 - "$out/telemetry_line/record-$mode-"
  done
  # Streams: two bytes of read-size seed, then a stretch of the log.
  { printf 'AB'; head -c 4096 "$log"; } | seed telemetry_stream head
  { printf 'CD'; tail -c 4096 "$log"; } | seed telemetry_stream tail
  # A reboot: the log's head again after a cut mid-line.
  { printf 'EF'; head -c 1500 "$log"; head -c 1500 "$log"; } | seed telemetry_stream reboot
  source="the firmware in simavr ($(wc -l < "$log") lines of startup.elf's UART)"
else
  echo "corpus.sh: no PIL twin or startup.elf: the telemetry seeds are docs/serial-log.md's examples" >&2
  grep -E '^[HDE],' "$root/docs/serial-log.md" | grep -v 'XX' | split -l 1 - "$out/telemetry_line/doc-" || true
  { printf 'AB'; grep -E '^[HDE],' "$root/docs/serial-log.md"; } | seed telemetry_stream doc
  source="docs/serial-log.md"
fi
# The round trip draws its own values; a few bytes get it going.
printf '\x01\x02\x03\x04\x05\x06\x07\x08\x09\x0a\x0b\x0c\x0d\x0e\x0f\x10' | seed telemetry_roundtrip start

for t in "$out"/*/; do
  printf '%-20s %3d seeds\n' "$(basename "$t")" "$(ls "$t" | wc -l)"
done
echo "telemetry seeds from $source; csv_log seeds from ../shared: $csv_seeds"
