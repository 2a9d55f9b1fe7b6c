"""Scenes for Footfall's tests, demo and measurements (not part of the extension).

``gait``, ``terrain`` and ``scenes`` design walks, terrains and seeded random scenes in numpy;
``build`` builds them in Blender, dressed with the extension's sample character
(``sample/character.py``, the one *Add › Footfall Stairs Sample* uses); ``measurement``
measures a bake against the terrain's own description; ``bakes`` bakes and measures one. The
classic sample walk is the extension's own (``sample/walk_scene.py``). Load the package from
its folder (``tools/blender_env.load_sample_scenes``), which makes this tree importable as
``footfall`` for it.
"""
