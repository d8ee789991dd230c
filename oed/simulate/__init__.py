"""Logs with a known answer: motions, injected sensor effects (an independent oracle for the
identification), measurements, and the random-against-optimal comparison of ``oed compare``."""
