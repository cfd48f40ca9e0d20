#!/usr/bin/env bash
# Grows the committed corpus, fuzz/seeds/<target>/: each target is fuzzed
# for SECONDS from the project's own files (fuzz/corpus.sh --own: no
# ../shared data, which may not be committed) and from the seeds already
# there, and libFuzzer's merge keeps the smallest set of inputs that covers
# what all of them cover. Commit the result; the workspace's tests run every
# seed through its target's property (tests/tests/fuzz_corpus.rs).
#
#   bash fuzz/grow-seeds.sh SECONDS [TARGET...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root/fuzz"
seconds="${1:?usage: fuzz/grow-seeds.sh SECONDS [TARGET...]}"
shift
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  # Every target: one per file in fuzz_targets/.
  mapfile -t targets < <(cd fuzz_targets && ls *.rs | sed 's/\.rs$//')
fi
export RUSTC_BOOTSTRAP=1
cargo fuzz build -O --debug-assertions
bash corpus.sh --own
bin="$root/fuzz/target/x86_64-unknown-linux-gnu/release"
work="$root/fuzz/artifacts/grow"
rm -rf "$work"
for t in "${targets[@]}"; do
  mkdir -p "$work/$t" "seeds/$t"
  # Fuzz into a scratch corpus, from the own-file seeds and the committed ones.
  "$bin/$t" "$work/$t" "corpus/$t" "seeds/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$work/$t-" > "$work/$t.log" 2>&1 || { tail -n 30 "$work/$t.log"; echo "grow-seeds: $t found something: $(ls "$work/$t"-* 2>/dev/null)"; exit 1; }
  mkdir -p "$work/$t-merged"
  "$bin/$t" -merge=1 "$work/$t-merged" "seeds/$t" "corpus/$t" "$work/$t" > "$work/$t-merge.log" 2>&1
  rm -rf "seeds/$t"
  mv "$work/$t-merged" "seeds/$t"
  printf '%-20s %4d seeds, %6d bytes\n' "$t" "$(ls "seeds/$t" | wc -l)" "$(cat "seeds/$t"/* | wc -c)"
done
