"""Push-T on PyPI's gym-pusht (pymunk 6), with deployment-time obstacle regions."""
