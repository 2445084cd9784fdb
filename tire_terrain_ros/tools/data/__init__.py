"""Measured and reference data sources that the fitting tools fit the spoke model to."""
