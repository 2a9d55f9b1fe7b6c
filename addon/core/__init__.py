"""The bpy-free engine: rotations, the CCD leg solver, steps, foot placement, pelvis, blending.

Everything here takes numpy arrays shaped ``(frames, ...)`` and plain dataclasses, and never
imports ``bpy``: it can be tested and reasoned about without Blender.
"""
