"""The shipped airframe files (one TOML file per helicopter, docs/airframes.md), as the package data
`aero.airframes`: pyproject.toml maps this folder to that package, so that an installed wheel and a clone
both find them by name with `importlib.resources` (aero/airframe_file.py: AIRFRAMES_DIR).
"""
