"""What every kind of run shares (evolution's and PPO's): the env config, the run-kind protocols,
the run folder, its reader and checkpoints, and the tools that look at a run (replay's episode,
video, plots)."""
