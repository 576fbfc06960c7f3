"""The benchmark problem sets, each reproducible from a seed."""
