"""Looking into runs and planners: latency bench, roofline, replay, conformance checks."""
