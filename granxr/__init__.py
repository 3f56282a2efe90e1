"""granxr: labelled simulation and analysis of 2D granular gases (placeholder, being built)."""
__version__ = "0.1.0"
