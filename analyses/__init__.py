"""Pure analysis functions on granxr trajectory datasets (installed as ``granxr.analyses``)."""
