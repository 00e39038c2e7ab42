"""Figures (matplotlib, Agg backend) and pyvista renders; never called from solver loops."""
