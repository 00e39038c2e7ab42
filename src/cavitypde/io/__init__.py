"""Writers: CSV/JSON output folders and VTK files (meshio)."""
