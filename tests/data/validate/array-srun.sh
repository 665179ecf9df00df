#!/bin/bash
# Written by `shearband slurm`: one array task per scene, each its own MPI run of
# `shearband validate` (theory, deck, DEM run, extraction, comparison, report).
# Submit with submit.sh (it also queues gather.sh to run after every task).
#SBATCH --job-name=shearband
#SBATCH --array=0-1
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=01:30:00
#SBATCH --output=/scratch/me/sweep/logs/%x-%A_%a.out
#SBATCH --partition=short
set -euo pipefail

ROOT=/scratch/me/sweep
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
module load lammps
source ~/venvs/shearband/bin/activate
export OMP_NUM_THREADS=1
LAUNCHER="srun -n $n"
echo "task $i: ${SCENES[$i]} -> ${REPORTS[$i]} with $LAUNCHER"
exec shearband validate "${SCENES[$i]}" --out "${REPORTS[$i]}" --np "$n" --launcher "$LAUNCHER" --no-progress
