"""Steerers: how a plan is made from a policy, a rollout model and the scene's constraints."""
