"""Benchmarks of the flop_ros model (`make bench`, i.e. `python -m bench`)."""
