"""inspo-bench: inference-time steering of generative robot policies under deployment-time constraints."""

__version__ = "0.1.0"
