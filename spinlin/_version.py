"""spinlin version (kept apart so that light modules need not import the package)."""

__version__ = "0.1.0"
