"""Footfall: bake walks and runs onto uneven terrain (Burdka & Rohleder 2017).

This file only wires the extension together. Submodules are imported inside ``register`` so
that the bpy-free core (``addon.core``) can be imported without Blender.
"""


def register():
    from . import operators
    from .addon import properties, ui

    properties.register()
    operators.register()
    ui.register()


def unregister():
    from . import operators
    from .addon import properties, ui

    ui.unregister()
    operators.unregister()
    properties.unregister()
