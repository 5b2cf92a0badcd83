"""Running safely: Ctrl-C deferred around native solves, bounded reading and the one atomic
writer, batches on joblib or dask, a local dask cluster.
"""
