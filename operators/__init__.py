"""Operators and the command line: they validate input, call the engine, report."""

import bpy

from . import annotate, bake, cli, legs, sample, steps, trajectories

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(
    bake.classes + legs.classes + sample.classes + steps.classes + trajectories.classes
)


def register():
    _register_classes()
    annotate.register()
    cli.register()


def unregister():
    cli.unregister()
    annotate.unregister()
    _unregister_classes()
