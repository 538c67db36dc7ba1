"""Tasks: real simulators, their differentiable rollout models and their scene generators."""
