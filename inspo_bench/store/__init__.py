"""What is stored: the results database, run identity, scene caches, demonstration files."""
