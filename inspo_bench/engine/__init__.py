"""What plays runs: recipe, worker, episode loop, runs, executors, plans."""
