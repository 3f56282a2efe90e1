"""Simulator plugins of granxr (installed as ``granxr.simulators``)."""
