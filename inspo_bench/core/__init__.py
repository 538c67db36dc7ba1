"""Types, protocols and helpers every layer uses."""
