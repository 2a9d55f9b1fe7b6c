"""A stand-in for ``bpy.types.UILayout`` headless, where Blender has no UI layout to draw into.

It records what a panel's ``draw`` asks for, and checks it as Blender would: every icon,
property, operator, operator property, list and menu named must exist. Each operator button
is kept with its properties and whether the layout itself draws it enabled (a layout's
``enabled = False`` greys its buttons without a reason; Blender's own greying comes from the
operator's ``poll``).
"""

from dataclasses import dataclass, field
from types import SimpleNamespace

from harness import bpy

ICONS = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())


@dataclass
class Button:
    """One operator button: its operator, text (None: the operator's name), properties set,
    and whether its layout draws it enabled."""

    idname: str
    text: str | None
    enabled: bool
    properties: dict = field(default_factory=dict)


class _Properties:
    """The operator properties a button sets: only the operator's own."""

    def __init__(self, button, rna):
        object.__setattr__(self, "_button", button)
        object.__setattr__(self, "_rna", rna)

    def __setattr__(self, key, value):
        assert key in self._rna.properties, (self._button.idname, key)
        self._button.properties[key] = value


class RecordingLayout:
    """Records ``("label", text)``, ``("prop", name)``, ``("operator", idname)``,
    ``("list", list_id)`` and ``("menu", name)`` into ``calls``, and operator buttons into
    ``buttons``, shared by the layout and every row, column and box made from it."""

    def __init__(self, calls=None, buttons=None, parent=None):
        self.calls = [] if calls is None else calls
        self.buttons = [] if buttons is None else buttons
        self._parent = parent
        self.use_property_split = False
        self.use_property_decorate = True
        self.enabled = True
        self.active = True
        self.alignment = 'EXPAND'

    @property
    def drawn_enabled(self) -> bool:
        return self.enabled and (self._parent is None or self._parent.drawn_enabled)

    def _child(self, *args, **kwargs):
        return RecordingLayout(self.calls, self.buttons, self)

    row = column = box = split = grid_flow = column_flow = _child

    @staticmethod
    def _icon(icon):
        assert icon in ICONS, icon

    def label(self, text="", icon='NONE', **kwargs):
        self._icon(icon)
        self.calls.append(("label", text))

    def prop(self, data, name, text=None, icon='NONE', **kwargs):
        self._icon(icon)
        assert name in data.bl_rna.properties, name
        self.calls.append(("prop", name))

    def prop_search(self, data, name, search_data, search_name, **kwargs):
        assert name in data.bl_rna.properties and search_name in search_data.bl_rna.properties
        self.calls.append(("prop", name))

    def operator(self, idname, text=None, icon='NONE', **kwargs):
        self._icon(icon)
        module, name = idname.split(".")
        rna = getattr(getattr(bpy.ops, module), name).get_rna_type()
        self.calls.append(("operator", idname))
        button = Button(idname, text, self.drawn_enabled)
        self.buttons.append(button)
        return _Properties(button, rna)

    def template_list(self, list_type, list_id, data, name, active_data, active_name, **kwargs):
        assert hasattr(bpy.types, list_type)
        assert name in data.bl_rna.properties and active_name in active_data.bl_rna.properties
        assert active_data.bl_rna.properties[active_name].type == 'INT'
        self.calls.append(("list", list_id))

    def separator(self, **kwargs):
        pass

    def menu(self, name, **kwargs):
        assert hasattr(bpy.types, name), name
        self.calls.append(("menu", name))


def draw(panel, context) -> RecordingLayout:
    """Run ``panel``'s draw code (a Panel, Menu or UIList class's ``draw``) into a recording
    layout, and return the layout."""
    layout = RecordingLayout()
    panel.draw(SimpleNamespace(layout=layout), context)
    return layout
