"""Scenes for Footfall's tests, demo and measurements (not part of the extension).

``walk_scene.py`` is the classic sample walk (also run as a script); ``gait``, ``terrain`` and
``scenes`` design walks, terrains and seeded random scenes in numpy; ``build`` and
``character`` build them in Blender; ``measurement`` measures a bake against the terrain's own
description. Load the package from its folder (``tools/blender_env.load_sample_scenes``).
"""
