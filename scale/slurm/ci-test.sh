#!/usr/bin/env bash
# CI: a 400-run campaign as a 4-task Slurm job array on a private
# single-node cluster (cluster.sh), merged, must be byte for byte the
# single-machine report (both without wall time). TWIN: the twin binary.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
twin=${TWIN:-$here/../../target/release/twin}
twin=$(cd "$(dirname "$twin")" && pwd)/$(basename "$twin")
work=$(mktemp -d /tmp/twin-slurm.XXXXXX)
trap '"$here/cluster.sh" stop "$work/cluster"' EXIT
runs=${SLURM_CI_RUNS:-400}
"$here/cluster.sh" start "$work/cluster"
export SLURM_CONF=$work/cluster/slurm.conf
start=$SECONDS
"$twin" validate --runs "$runs" --seed 7 --no-wall-time --json "$work/single.json" > "$work/single.txt" || [ $? -eq 1 ]
single_s=$((SECONDS - start))
start=$SECONDS
TWIN=$twin sbatch --wait --array=0-3 --chdir "$work" --output "$work/task-%a.out" \
  "$here/validate-array.sbatch" "$work/shards" --runs "$runs" --seed 7
array_s=$((SECONDS - start))
"$twin" validate merge "$work"/shards/shard-*.json --no-wall-time --json "$work/merged.json" > "$work/merged.txt" || [ $? -eq 1 ]
for i in 0 1 2 3; do
  grep -q "^  $((runs / 4)) runs" "$work/task-$i.out" || { echo "slurm-ci: task $i did not run its shard:"; cat "$work/task-$i.out"; exit 1; } >&2
done
if ! cmp "$work/single.json" "$work/merged.json"; then
  echo "slurm-ci: the merged report differs from the single-machine one ($work)" >&2
  diff <(head -c 2000 "$work/single.json") <(head -c 2000 "$work/merged.json") >&2 || true
  trap - EXIT
  "$here/cluster.sh" stop "$work/cluster"
  exit 1
fi
echo "slurm-ci: $runs runs as a 4-task array (${array_s} s) merged = single machine (${single_s} s), $(stat -c %s "$work/merged.json") bytes identical"
rm -rf "$work/shards"
