"""PainSettings: the fields' metadata is complete and consistent (it is the one
declaration the Blender properties, the sidebar and the batch settings are built from)."""

import dataclasses
import fractions
import math

import numpy as np
import pytest
from clips import SAMPLES, read_clip

from painanim import pipeline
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
        assert len(m["props"]) == 2 and m["clip"] in ("reaction", "walk", "idle") and len(m["custom"]) == 2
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


# ---------------------------------------------------------------------------------
# validation at the boundary: type, finiteness, range, the result's budget
# ---------------------------------------------------------------------------------

def _field(name):
    return next(f for f in FIELDS if f.name == name)


def _refused(data, name, *shown):
    """``data`` is refused both by from_dict and by validate, naming ``name``, what is
    allowed and each of ``shown``."""
    with pytest.raises(ValueError) as info:
        PainSettings.from_dict(data)
    message = str(info.value)
    assert f"'{name}'" in message and "allowed:" in message, message
    for text in shown:
        assert text in message, message
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    with pytest.raises(ValueError, match=name):
        PainSettings(**kw).validate()
    return message


@pytest.mark.parametrize("data, name, shown", [
    ({"seed": "abc"}, "seed", ("'abc'", "an integer from 0 to 2147483647")),
    ({"seed": 1.5}, "seed", ("1.5", "whole number")),
    ({"seed": True}, "seed", ("True",)),
    ({"seed": -1}, "seed", ("-1", "out of range")),
    ({"seed": 10 ** 5000}, "seed", ("an integer of about 5001 digits",)),
    ({"loop_blend_frames": "6"}, "loop_blend_frames", ("'6'", "from 1 to 300")),
    ({"loop_blend_frames": 1e308}, "loop_blend_frames", ("1e+308",)),
    ({"loop_blend_frames": math.inf}, "loop_blend_frames", ("inf",)),
    ({"walk_range": [True, 5]}, "walk_range", ("True", "whole frames")),
    ({"walk_range": [0, 5.5]}, "walk_range", ("5.5",)),
    ({"walk_range": [0, 10 ** 7]}, "walk_range", ("10000000", "1048574")),
    ({"pain_decay": 1e300}, "pain_decay", ("1e+300", "from 0.05 to 600 seconds")),
    ({"pain_decay": math.inf}, "pain_decay", ("inf",)),
    ({"approach_seconds": math.inf}, "approach_seconds", ("inf", "not a finite number")),
    ({"stationary_seconds": 1e7}, "stationary_seconds", ("10000000.0", "or null")),
    ({"min_loop_seconds": 1e9}, "min_loop_seconds", ("1000000000.0",)),
    ({"blend_seconds": 1e9}, "blend_seconds", ("from 0 to 10 seconds",)),
    ({"final_walk_seconds": 1e6}, "final_walk_seconds", ("1000000.0",)),
    ({"hand_seconds": 1e9}, "hand_seconds", ("1000000000.0",)),
    ({"loop_blend_seconds": math.inf}, "loop_blend_seconds", ("inf",)),
    ({"pain_strength": 1e308}, "pain_strength", ("1e+308", "from 0.01 to 100")),
    ({"pain_strength": "1"}, "pain_strength", ("'1'", "not a number")),
    ({"theta_lower": 1e-300}, "theta_lower", ("1e-300",)),
    ({"theta_upper": 1e-300}, "theta_upper", ("1e-300",)),
    ({"head_radius": math.nan}, "head_radius", ("nan",)),
    ({"head_radius": -1}, "head_radius", ("-1",)),
    ({"head_radius": 0}, "head_radius", ("0", "(a length)")),
    ({"impact_point": [math.nan, 0, 0]}, "impact_point", ("nan", "three numbers")),
    ({"impact_point": [1e308, 0, 0]}, "impact_point", ("1e+308",)),
    ({"impact_point": [0, 0]}, "impact_point", ("a list of 3",)),
    ({"arc": [0.1, -math.inf, 0.1]}, "arc", ("-inf",)),
    ({"fps": 0}, "fps", ("from 1 to 1000",)),
    ({"fps": 1e9}, "fps", ("1000000000.0",)),
    ({"hand": 3}, "hand", ("3", "'right', 'left', 'auto'")),
    ({"impact_bone": ""}, "impact_bone", ("''", "a name")),
    ({"seed": None}, "seed", ("null",)),
])
def test_bad_values_are_refused_naming_the_field_the_value_and_the_range(data, name, shown):
    _refused(data, name, *shown)


NUMERIC = [f for f in FIELDS if f.metadata["kind"] in ("number", "integer", "vector", "frames")]


@pytest.mark.parametrize("f", NUMERIC, ids=[f.name for f in NUMERIC])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, True, "1", [1.0], 10 ** 400, -1e308])
def test_no_number_field_takes_a_non_finite_or_foreign_value(f, bad):
    """NaN, Infinity, -Infinity, a bool, a string, a list, a huge integer, anywhere."""
    kind = f.metadata["kind"]
    value = bad if kind in ("number", "integer") else [bad, 1, 2][:2 if kind == "frames" else 3]
    if kind == "frames" and bad in (math.inf, 10 ** 400):
        value = [0, bad]
    _refused({f.name: value}, f.name)


def _minimal(**kw):
    """Settings whose result is as short as the settings allow (every time at its least,
    the pain already below its thresholds), so one field at its limit fits the budget."""
    base = {f.name: f.metadata["min"] for f in FIELDS if f.metadata.get("unit") == "seconds" and f.default}
    base.update(pain_strength=0.01, theta_lower=0.4, theta_upper=0.2, fps=30.0)
    base.update(kw)
    return PainSettings(**base)


@pytest.mark.parametrize("f", NUMERIC, ids=[f.name for f in NUMERIC])
def test_every_metadata_limit_is_what_validate_enforces(f):
    m = f.metadata
    lo, hi = m["min"], m["max"]
    step = 1 if m["kind"] in ("integer", "frames") else max(abs(lo), abs(hi), 1.0) * 1e-9

    def as_value(x):
        if m["kind"] == "vector":
            return (x, x, x)
        if m["kind"] == "frames":
            return (x, x + 1) if x <= lo else (x - 1, x)
        return x

    for x in (lo, hi):
        kw = {f.name: as_value(x)}
        # theta_upper must stay below theta_lower, both in 0.001 .. 100: the upper one at
        # 100 or the lower one at 0.001 are in range but refused for that.
        if (f.name, x) in (("theta_upper", hi), ("theta_lower", lo)):
            kw.update(theta_lower=x, theta_upper=x)
            with pytest.raises(ValueError, match="'theta_upper'.*must be below theta_lower"):
                _minimal(**kw).validate()
        else:
            _minimal(**kw).validate()
    for x in (lo - step, hi + step):
        with pytest.raises(ValueError, match=f"'{f.name}'.*out of range"):
            _minimal(**{f.name: as_value(x)}).validate()


def test_defaults_and_automatic_values_validate():
    assert PainSettings().validate() == PainSettings()
    assert PainSettings(fps=None, impact_point=None, stationary_seconds=None).validate().fps is None
    for f in FIELDS:
        m = f.metadata
        if "custom" in m:
            PainSettings(**{f.name: m["custom"]}).validate()
        for item in m.get("items", ()):
            PainSettings(**{f.name: item[0]}).validate()


def test_the_result_budget_is_checked_from_the_pain_and_the_times():
    s = PainSettings()
    assert 20 < s.result_seconds() < 30
    message = None
    with pytest.raises(ValueError) as info:
        PainSettings(approach_seconds=600.0).validate()
    message = str(info.value)
    assert "approach_seconds" in message and f"at most {st.MAX_RESULT_SECONDS:g} s" in message
    with pytest.raises(ValueError, match="theta_upper"):   # 600 ln(100 / 0.001) s of pain
        PainSettings(pain_strength=100.0, pain_decay=600.0, theta_lower=0.002, theta_upper=0.001).validate()
    with pytest.raises(ValueError, match="frames at 1000 fps"):
        PainSettings(fps=1000.0, stationary_seconds=60.0).validate()
    PainSettings(fps=None, stationary_seconds=60.0).validate()   # the reaction's rate: checked in seconds
    with pytest.raises(ValueError, match=f"{st.MAX_RESULT_FRAMES} frames"):
        PainSettings(fps=None, stationary_seconds=60.0).check_result_budget(1000.0)
    # Every time setting at its own limit: each fits alone, not all together.
    for f in FIELDS:
        if f.metadata.get("unit") == "seconds":
            _minimal(**{f.name: f.metadata["max"]}).validate()


NASTY = [None, True, False, "abc", "", b"x", [], {}, (), [1, 2], [1, 2, 3], [math.nan] * 3, object(), math.nan,
         math.inf, -math.inf, 10 ** 5000, -10 ** 40, 1e308, -1e308, 5e-324, 0, -1, 1.5, 3, complex(1, 1),
         fractions.Fraction(10 ** 400, 3), np.float32("nan"), np.float64(1e300), np.int64(7), np.array([1.0, 2.0, 3.0])]


def test_validate_raises_nothing_but_value_error():
    rng = np.random.default_rng(13)
    names = [f.name for f in FIELDS]
    cases = [{name: value} for name in names for value in NASTY]
    cases += [{str(n): NASTY[int(rng.integers(len(NASTY)))] for n in rng.choice(names, size=int(rng.integers(1, 6)))}
              for _ in range(500)]
    accepted = 0
    for kw in cases:
        for build in ("validate", "from_dict"):
            try:
                PainSettings(**kw).validate() if build == "validate" else PainSettings.from_dict(kw)
                accepted += 1
            except ValueError as exc:
                assert str(exc).startswith("setting"), str(exc)
    assert 0 < accepted < len(cases) // 2


def test_from_dict_names_unknown_keys_and_takes_lists_for_tuples():
    with pytest.raises(ValueError, match="unknown setting 'pain_decy'.*did you mean 'pain_decay'"):
        PainSettings.from_dict({"pain_decy": 3.0})
    with pytest.raises(ValueError, match="unknown setting 3"):
        PainSettings.from_dict({3: 1})
    with pytest.raises(ValueError, match="must be a JSON object"):
        PainSettings.from_dict([("seed", 1)])
    with pytest.raises(ValueError, match="'arc'.*not a list"):
        PainSettings.from_dict({"arc": "0.1 0.1 0.1"})
    s = PainSettings.from_dict({"arc": [0.1, 0.2, 0.05], "walk_range": [3, 90], "seed": 4})
    assert s.arc == (0.1, 0.2, 0.05) and s.walk_range == (3, 90) and PainSettings.from_dict(s.to_dict()) == s


def test_the_result_stays_within_the_budget_the_settings_state():
    walk = read_clip(SAMPLES / "walk_cmu_131_01.bvh")
    reaction = read_clip(SAMPLES / "reaction_boxing_hit_fall_getup.bvh")
    for kw in ({}, {"pain_decay": 14.0}, {"stationary_seconds": 2.0, "final_walk_seconds": 4.0}):
        s = PainSettings(**kw)
        result = pipeline.make_it_hurt(walk, reaction, s)
        clip = reaction.num_frames / reaction.fps
        assert result.motion.num_frames <= math.ceil((s.result_seconds() + clip) * s.fps)
