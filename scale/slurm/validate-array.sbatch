#!/usr/bin/env bash
# One shard of a `twin validate` campaign as one task of a Slurm job array.
#
#   sbatch --array=0-(N-1) scale/slurm/validate-array.sbatch OUT_DIR [twin validate options...]
#   twin validate merge OUT_DIR/shard-*.json --json merged.json --no-wall-time
#
# Task i of N runs the campaign's runs i, i+N, i+2N, ... (`--shard i/N`) on
# the CPUs Slurm gave it (--cpus-per-task, default 1) and writes
# OUT_DIR/shard-i.json without its wall time, so the merged report is the
# one a single machine writes with `--no-wall-time`, byte for byte
# (docs/scale-out.md). TWIN names the twin binary (default: `twin` on PATH).
# A shard that finds the gains NOT SAFE still wrote its report (exit 1 of
# twin validate): the verdict is the merge's, so the task succeeds; bad
# input (2) or a failed run (3) fails it.
#SBATCH --job-name=twin-validate
#SBATCH --cpus-per-task=1
#SBATCH --output=twin-validate-%A_%a.out
set -uo pipefail
if [ $# -lt 1 ]; then
  echo "usage: sbatch --array=0-(N-1) $0 OUT_DIR [twin validate options...]" >&2
  exit 2
fi
out=$1
shift
: "${SLURM_ARRAY_TASK_ID:?not a job array task: submit with sbatch --array=0-(N-1)}"
: "${SLURM_ARRAY_TASK_COUNT:?not a job array task: submit with sbatch --array=0-(N-1)}"
mkdir -p "$out" || exit 2
"${TWIN:-twin}" validate "$@" --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" --no-wall-time --json "$out/shard-$SLURM_ARRAY_TASK_ID.json"
rc=$?
if [ "$rc" -eq 0 ] || [ "$rc" -eq 1 ]; then exit 0; fi
exit "$rc"
