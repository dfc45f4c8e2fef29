"""Baselines that write the same run folders as evolution, so that the run tools and the study
compare them on equal terms (today: stable-baselines3's PPO)."""
