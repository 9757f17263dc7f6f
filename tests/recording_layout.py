"""A stand-in for a panel's ``layout`` (panels cannot draw headless, see the Blender
notes): it records what is drawn and checks that every drawn property and operator
exists, so a panel can be drawn in a test against the real registered properties."""


class OperatorProperties:
    """What ``layout.operator`` returns: setting a property the operator lacks fails;
    the values set are kept in ``values``."""

    def __init__(self, rna):
        object.__setattr__(self, "values", {})
        object.__setattr__(self, "_rna", rna)

    def __setattr__(self, name, value):
        assert name in self._rna.properties, f"operator {self._rna.identifier} has no property {name!r}"
        self.values[name] = value


class RecordingLayout:
    """Records ``(kind, data, name)`` for each ``prop``/``prop_search``, ``("label", None,
    text)`` and ``("operator", properties, idname)``; every child layout shares the
    parent's log."""

    def __init__(self, bpy, log=None, shown=None):
        self._bpy = bpy
        self.log = [] if log is None else log
        self.shown = [] if shown is None else shown   # (kind, text, use_property_split) of each text drawn
        self.use_property_split = False

    def _child(self, *a, heading="", **k):
        child = RecordingLayout(self._bpy, self.log, self.shown)
        child.use_property_split = self.use_property_split
        if heading:
            self.shown.append(("heading", heading, self.use_property_split))
        return child

    row = column = box = split = column_flow = grid_flow = _child

    def _check_icon(self, kw):
        """An icon Blender does not have fails (a real panel would raise drawing it)."""
        icon = kw.get("icon")
        if icon is not None:
            icons = self._bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items
            assert icon in icons, f"no icon {icon!r}"

    def label(self, text="", **kw):
        self._check_icon(kw)
        self.log.append(("label", None, text))

    def _show_prop(self, data, name, kw):
        self._check_icon(kw)
        prop = data.bl_rna.properties[name]
        kind = "check" if prop.type == "BOOLEAN" and not getattr(prop, "is_array", False) else "prop"
        self.shown.append((kind, kw.get("text", prop.name), self.use_property_split))

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.log.append(("prop", data, name))
        self._show_prop(data, name, kw)

    def prop_search(self, data, name, search_data, search_prop, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        assert hasattr(search_data, search_prop)
        self.log.append(("prop_search", data, name))
        self._show_prop(data, name, kw)

    def operator(self, idname, **kw):
        mod, op = idname.split(".")
        rna = getattr(getattr(self._bpy.ops, mod), op).get_rna_type()   # raises if missing
        self._check_icon(kw)
        props = OperatorProperties(rna)
        self.log.append(("operator", props, idname))
        return props

    def menu(self, menu, **kw):
        assert isinstance(getattr(self._bpy.types, menu, None), type), f"no menu {menu!r}"
        self.log.append(("menu", None, menu))

    def separator(self, **kw):
        pass

    def panel(self, idname, default_closed=False, **kw):
        """A layout panel: ``(header, body)``, drawn open so the test sees its body."""
        return self._child(), self._child()

    def props(self):
        """Names of the properties drawn so far."""
        return [name for kind, _, name in self.log if kind in ("prop", "prop_search")]

    def labels(self):
        return [text for kind, _, text in self.log if kind == "label"]
