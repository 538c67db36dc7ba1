"""Generative policies (Drifting, Diffusion Policy) behind one protocol."""
