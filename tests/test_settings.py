"""PainSettings: the fields' metadata is complete and consistent (it is the one
declaration the Blender properties, the sidebar and the batch settings are built from)."""

import dataclasses

import pytest

from painanim import settings as st
from painanim.settings import PainSettings

FIELDS = dataclasses.fields(PainSettings)


@pytest.mark.parametrize("f", FIELDS, ids=[f.name for f in FIELDS])
def test_every_field_is_described_once_in_its_metadata(f):
    m = f.metadata
    assert m["kind"] in st.KINDS and m["section"] in dict(st.SECTIONS)
    assert m["label"] and m["description"] and m["description"][0].isupper()
    optional = st.is_optional(f)
    assert (f.default is None) <= optional, "only an optional field may default to None"
    if optional:
        assert m["auto"] and ("custom" in m or "decided_by" in m)
        assert "decided_by" in m or m["switch"][0].startswith("use_")
    values = [v for v in (f.default, m.get("custom")) if v is not None]
    if m["kind"] in ("number", "integer", "vector", "frames"):
        lo, hi = m["min"], m["max"]
        assert lo < hi
        assert lo <= m.get("soft_min", lo) < m.get("soft_max", hi) <= hi
        for v in values:
            for x in (v if isinstance(v, tuple) else (v,)):
                assert lo <= x <= hi or m["kind"] == "frames", f"{f.name}: {v} outside {lo}..{hi}"
        assert m["kind"] != "integer" or all(isinstance(v, int) for v in values)
    if m["kind"] == "choice":
        ids = [item[0] for item in m["items"]]
        assert f.default in ids and all(len(item) == 3 and all(item) for item in m["items"])
    if m["kind"] == "frames":
        assert len(m["props"]) == 2 and m["clip"] in ("reaction", "walk") and len(m["custom"]) == 2
    if m["kind"] == "vector":
        assert m["vector"] in ("point", "xyz") and len(m["custom"]) == 3
    if m.get("unit") == "seconds":
        assert "seconds" in m["description"] and m["max"] <= st.MAX_SECONDS


def test_every_section_has_fields_and_every_field_a_section():
    named = [f.name for key, _ in st.SECTIONS for f in st.section_fields(key)]
    assert sorted(named) == sorted(f.name for f in FIELDS)
    assert all(st.section_fields(key) for key, _ in st.SECTIONS)


def test_a_setting_with_an_unknown_kind_or_section_is_refused():
    with pytest.raises(ValueError, match="kind"):
        st.setting(1, "colour", label="X", description="X", section="timing")
    with pytest.raises(ValueError, match="section"):
        st.setting(1, "number", label="X", description="X", section="nowhere", min=0, max=2)
