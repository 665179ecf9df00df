#!/bin/bash
# Written by `shearband slurm`: one array task per scene, each its own MPI run of
# `shearband validate` (theory, deck, DEM run, extraction, comparison, report).
# Submit with submit.sh (it also queues gather.sh to run after every task).
#SBATCH --job-name=shearband
#SBATCH --array=0-1
#SBATCH --ntasks=8
#SBATCH --cpus-per-task=1
#SBATCH --time=1-00:00:00
#SBATCH --output=/scratch/me/sweep/logs/%x-%A_%a.out
#SBATCH --account=granular
set -euo pipefail

ROOT=/scratch/me/sweep
SHEARBAND=/home/me/shearband/.venv/bin/shearband
LMP=/home/me/shearband/.venv/bin/lmp
SCENES=(
  scenes/00-sweep-bb-h10-u0.5.toml
  scenes/01-sweep-bb-h10-u1.toml
)
REPORTS=(
  results/sweep-bb-h10-u0.5-aaaaaaaaaaaa
  results/sweep-bb-h10-u1-bbbbbbbbbbbb
)

i="${SLURM_ARRAY_TASK_ID:?run this script with sbatch (it is a job array)}"
n="${SLURM_NTASKS:?no SLURM_NTASKS: run this script with sbatch}"
cd "$ROOT"
export OMP_NUM_THREADS=1
HOSTS="$ROOT/logs/hosts.${SLURM_ARRAY_JOB_ID:-0}_$i"
srun -n "$n" hostname | sort > "$HOSTS"   # one line per rank of this allocation
LAUNCHER="/home/me/shearband/.venv/bin/mpirun -np $n -hostfile $HOSTS"
echo "task $i: ${SCENES[$i]} -> ${REPORTS[$i]} with $LAUNCHER $LMP"
exec "$SHEARBAND" validate "${SCENES[$i]}" --out "${REPORTS[$i]}" --np "$n" --launcher "$LAUNCHER" --lmp "$LMP"
