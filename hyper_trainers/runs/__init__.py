"""One training run: its config, how it is prepared from the config, its run folder and
checkpoints, and the tools that look at a finished or running run (replay, plots, show)."""
