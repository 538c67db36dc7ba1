"""LIBERO-Spatial (the real benchmark's 10 tasks, offline through the [libero] extra) with a deployment-time
obstacle: the simulator, the policy's cameras and a scripted expert. The runner-side task and its suites
build on these."""
