#!/bin/bash
# Written by `shearband slurm`: gathers the array's report folders into one table and figure.
#SBATCH --job-name=shearband-gather
#SBATCH --ntasks=1
#SBATCH --time=00:30:00
#SBATCH --output=/scratch/me/sweep/logs/%x-%j.out
#SBATCH --partition=short
set -euo pipefail
cd /scratch/me/sweep
/home/me/shearband/.venv/bin/shearband gather --allow-missing --out gathered \
  results/sweep-bb-h10-u0.5-aaaaaaaaaaaa \
  results/sweep-bb-h10-u1-bbbbbbbbbbbb
