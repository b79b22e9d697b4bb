"""RESTIR benchmarks (make bench)."""
