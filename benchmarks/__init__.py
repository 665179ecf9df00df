"""The benchmark scripts, each run as ``python benchmarks/<name>.py`` or ``python -m
benchmarks.<name>`` (docs/benchmarks.md lists them), and the pieces they share
(:mod:`benchmarks.common`, :mod:`benchmarks.timing`)."""
