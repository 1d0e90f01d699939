"""Benchmarks of ncsbdd: `python -m benchmarks [--quick]`. Every figure is a ratio to a baseline
measured in the same run; see README.md beside this file."""
