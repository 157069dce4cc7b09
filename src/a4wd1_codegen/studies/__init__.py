"""Studies built on the simulation: Monte-Carlo robustness (threads, processes, Dask), gain
tuning, validation against MuJoCo, and the paper's and the mobile manipulator's reports."""
