"""VDub Studio: visual dubbing of an actor's mouth onto a dubbed audio track."""

__version__ = "0.1.0"
