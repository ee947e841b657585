"""Benchmarks: `make bench` prints timings as ratios against a baseline timed in the same run."""
