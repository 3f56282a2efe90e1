"""The paper's study (installed as ``granxr.study``): above the pure analyses, which it drives.

:mod:`granxr.study.paper` builds the scenes of every part at three scales, runs what is missing
on dask.distributed, analyses the runs from the catalog (``granxr.analyses``) and writes the
summary; :mod:`granxr.study.claims` decides each of the paper's claims by a fixed rule, with its
shared cause and its statistical power; :mod:`granxr.study.figures` draws the paper's figures.
Nothing in ``granxr.analyses`` or the simulators imports this package.
"""
