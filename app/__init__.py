"""Yarn Margin: how much yarn is left on every bobbin, measured with a binocular camera."""

__version__ = "0.1.0"
