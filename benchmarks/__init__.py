"""gebeam benchmarks: ``python -m benchmarks --help``."""
