"""The readings the diagnosis compares: lab tables as observations, their increments, and curve features."""
