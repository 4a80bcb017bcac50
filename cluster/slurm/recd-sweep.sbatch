#!/bin/bash
# A recd sweep as a Slurm job array: task I of N runs the cases whose index is I modulo N and
# writes OUT/shard-I-of-N.csv (recd takes I and N from SLURM_ARRAY_TASK_ID/_MIN/_STEP/_COUNT,
# and its thread count from SLURM_CPUS_PER_TASK).
#
#   sbatch --array=0-3 cluster/slurm/recd-sweep.sbatch SWEEP.toml OUT
#   # when every task is done (or chain it: sbatch --dependency=afterok:JOBID ...):
#   recd sweep merge OUT --sweep SWEEP.toml
#
# A task that failed or was killed is re-run alone, numbered as before, by giving the array's
# task count as RECD_SHARDS (a one-task array counts 1 task):
#   sbatch --array=2 --export=ALL,RECD_SHARDS=4 cluster/slurm/recd-sweep.sbatch SWEEP.toml OUT
# Its file is replaced atomically. RECD names the binary (default: recd on PATH).
#SBATCH --job-name=recd-sweep
#SBATCH --cpus-per-task=2
#SBATCH --output=recd-sweep-%A_%a.out
set -euo pipefail
if [ $# -ne 2 ]; then
    echo "usage: sbatch --array=0-(N-1) $0 SWEEP.toml OUT_DIR" >&2
    exit 2
fi
exec "${RECD:-recd}" sweep "$1" --out "$2"
