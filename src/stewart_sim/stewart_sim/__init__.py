"""stewart_sim: plant simulator, trajectory, bag tools and the `stewart-sim` orchestrator."""
