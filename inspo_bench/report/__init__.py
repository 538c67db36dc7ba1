"""Tables (and later figures) read back from the results database only."""
