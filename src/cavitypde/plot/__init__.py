"""Figures (matplotlib) and pyvista renders; never called from solver loops.

``style`` chooses the backend (``Agg`` inside the plot functions unless ``MPLBACKEND`` is set),
``figures`` draws the closed-model figures, ``asymmetric`` the buried-cavity ones, ``show`` inspects
and renders VTK files.
"""
