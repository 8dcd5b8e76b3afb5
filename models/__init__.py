"""The helicopter's MJCF (heli.xml) and its scene (scene.xml), as the package data `heli_mj.models`.

The repository keeps them here, beside their README; pyproject.toml maps this folder to the package
`heli_mj.models`, so that an installed wheel and a clone both find them with `importlib.resources`
(heli_mj/physics.py: MODELS_DIR).
"""
