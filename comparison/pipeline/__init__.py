"""The chain from a scene to its verdicts, and sets of scenes: :mod:`.validate` (theory -> deck ->
run -> extract -> compare -> report for one scene), :mod:`.sweeps` (several scenes at once within
the cores), :mod:`.cluster` (a SLURM job array), :mod:`.gather` (report folders into one table
and figure), :mod:`.cli` (their subcommands).  The pipeline calls the library (theory, dem,
comparison's measurement and report modules), never a command-line module.
"""
