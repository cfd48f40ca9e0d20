#!/usr/bin/env bash
# Builds the fuzz targets and runs each for a bounded time, two at a time
# (this machine has 2 cores), from the seed corpora fuzz/corpus.sh builds,
# the committed corpus (fuzz/seeds/) and the regression inputs
# (fuzz/regressions/).
# Fails when any target finds a crash, a leak, a timeout (10 s for one
# input) or an allocation past 2 GB; the input is left in
# fuzz/artifacts/<target>/ and the command to reproduce it is printed.
#
#   bash fuzz/run.sh SECONDS [TARGET...]     # default: every target
#
# FUZZ_RUNS=N also stops each target after N executions (whichever comes
# first); FUZZ_PARALLEL=K runs K targets at a time (default 2); FUZZ_OUT=DIR
# puts the logs, summaries and findings there (default fuzz/artifacts).
#
# Each target's summary (executions, speed, coverage) goes to
# fuzz/artifacts/<target>/summary.txt and is printed at the end.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root/fuzz"
seconds="${1:?usage: fuzz/run.sh SECONDS [TARGET...]}"
shift
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  # Every target: one per file in fuzz_targets/.
  mapfile -t targets < <(cd fuzz_targets && ls *.rs | sed 's/\.rs$//')
fi
export RUSTC_BOOTSTRAP=1   # cargo fuzz passes -Z flags; docs/fuzzing.md
cargo fuzz build -O --debug-assertions
[ -d corpus ] || bash corpus.sh
bin="$root/fuzz/target/x86_64-unknown-linux-gnu/release"

one() { # one TARGET SECONDS
  local t="$1" s="$2" art="$out/$1"
  mkdir -p "$art" "corpus/$t" "seeds/$t" "regressions/$t"
  # The working corpus grows in a scratch copy, so the seeds stay as built.
  local work="$art/corpus"
  mkdir -p "$work"
  if "$bin/$t" "$work" "corpus/$t" "seeds/$t" "regressions/$t" -max_total_time="$s" -timeout=10 -rss_limit_mb=2048 \
      ${FUZZ_RUNS:+-runs="$FUZZ_RUNS"} -artifact_prefix="$art/" -print_final_stats=1 > "$art/log.txt" 2>&1; then
    status=ok
  else
    status=FAILED
  fi
  local done_line execs speed
  done_line="$(grep -E '^#[0-9]+.*(DONE|cov:)' "$art/log.txt" | tail -n 1 || true)"
  execs="$(grep -E '^stat::number_of_executed_units' "$art/log.txt" | awk '{print $2}')"
  speed="$(grep -E '^stat::average_exec_per_sec' "$art/log.txt" | awk '{print $2}')"
  printf '%-20s %-6s %12s execs %8s/s  %s\n' "$t" "$status" "${execs:-?}" "${speed:-?}" \
    "$(echo "$done_line" | grep -oE 'cov: [0-9]+ ft: [0-9]+ corp: [0-9]+/[0-9]+[a-zA-Z]*' || true)" > "$art/summary.txt"
  [ "$status" = ok ] || { tail -n 40 "$art/log.txt"; echo "reproduce: $bin/$t $(ls "$art"/crash-* "$art"/leak-* "$art"/timeout-* "$art"/oom-* 2>/dev/null | head -n 1)"; return 1; }
}
export -f one
out="${FUZZ_OUT:-$root/fuzz/artifacts}"
export root bin out FUZZ_RUNS

rc=0
printf '%s\n' "${targets[@]}" | xargs -P "${FUZZ_PARALLEL:-2}" -I{} bash -c 'one {} '"$seconds" || rc=1
for t in "${targets[@]}"; do cat "$out/$t/summary.txt" 2>/dev/null || echo "$t: no summary"; done
exit $rc
