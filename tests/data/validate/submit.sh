#!/bin/bash
# Written by `shearband slurm`: queue the array, then the gather step after all its tasks.
set -euo pipefail
cd /scratch/me/sweep
mkdir -p logs
array=$(sbatch --parsable array.sh)
array="${array%%;*}"   # --parsable prints JOBID[;CLUSTER]
gather=$(sbatch --parsable --dependency="afterany:$array" gather.sh)
echo "array job $array (one task per scene), gather job ${gather%%;*} after it"
echo "results: $PWD/results/*/report.md; gathered: $PWD/gathered/sweep.md"
