"""Studies: parameter sweeps over a base mission, run on Dask `distributed` (`fleet sweep`).

plan: the sweep file and the cells it spans; cells: one cell on a worker; runner: the cluster,
progress and resume; results: the cache and the tables; heatmap: the figure.
"""
