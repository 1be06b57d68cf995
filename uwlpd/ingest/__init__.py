"""Batch ingest: recordings and simulated renders into a dataset, in local processes or on Dask."""
