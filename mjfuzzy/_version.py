"""The package's version, in a module of its own so that every room can read it without
importing the package's face (which hands on the public API)."""

__version__ = "0.7.0"
