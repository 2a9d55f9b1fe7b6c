"""Footfall’s engine and its Blender adapters."""
