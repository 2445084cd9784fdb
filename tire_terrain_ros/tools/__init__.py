"""Tools: fitting, diagnosis, reports, benchmarks."""
