"""The benchmark scripts, each run as ``python benchmarks/<name>.py`` or ``python -m
benchmarks.<name>`` (docs/benchmarks.md lists them), the pieces they share
(:mod:`benchmarks.common`, :mod:`benchmarks.timing`) and the time-step study's measurements
(:mod:`benchmarks.dt_runs`, of ``dt_study.py``)."""
