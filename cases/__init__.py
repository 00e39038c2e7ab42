"""The case library (TOML files and their data), shipped inside the package; see :mod:`cavitypde.cases`."""
