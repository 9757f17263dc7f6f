"""The typed report (painanim.report): JSON round trip, and a renamed or missing field
fails loudly instead of reading as 0 (docs/design.md §8)."""

import json

import pytest
from clips import read_clip

from painanim import pipeline, report
from painanim.settings import PainSettings


@pytest.fixture(scope="module")
def result():
    walk = read_clip("cmu/cmu_131_01_start_walk_stop.bvh")
    box = read_clip("assimp/boxing_hit_stagger_fall_getup.bvh")
    return pipeline.make_it_hurt(walk, box, PainSettings(hand="left"))


def test_report_is_typed_and_round_trips_through_json(result):
    rep = result.report
    assert isinstance(rep, report.PainReport)
    assert isinstance(rep.loop, report.LoopSummary) and isinstance(rep.pain, report.PainSchedule)
    assert isinstance(rep.hand_options, report.HandOptions)
    assert rep.transitions and all(isinstance(t, report.Transition) for t in rep.transitions)
    text = rep.to_json()
    back = report.PainReport.from_json(text)
    assert back == report.PainReport.from_dict(json.loads(text))
    assert back.to_dict() == json.loads(text)
    assert back.hand == "left" and back.loop.frames_sha1 == rep.loop.frames_sha1
    assert isinstance(back.event, report.EventSummary) and back.event == rep.event
    assert back.stages == [list(s) for s in result.stages]


def test_renamed_or_missing_fields_are_errors(result):
    data = result.report.to_dict()
    renamed = dict(data)
    renamed["palm_error"] = renamed.pop("palm_error_max")
    with pytest.raises(ValueError, match="unknown field 'palm_error'"):
        report.PainReport.from_dict(renamed)
    missing = dict(data)
    del missing["worst_pop_ratio"]
    with pytest.raises(ValueError, match="missing field 'worst_pop_ratio'"):
        report.PainReport.from_dict(missing)
    nested = json.loads(json.dumps(data))
    nested["loop"]["node_count"] = nested["loop"].pop("nodes")
    with pytest.raises(ValueError, match="LoopSummary: unknown field 'node_count'"):
        report.PainReport.from_dict(nested)
    with pytest.raises(AttributeError):
        result.report.palm_error  # noqa: B018  (a misspelt field is no silent default)


def test_cached_parses_each_text_once(result):
    text = result.report.to_json()
    a = report.cached(text)
    b = report.cached(str(text))  # an equal text from another read of the property
    assert a is b and a == report.PainReport.from_json(text)
    assert report.cached("") is None and report.cached("{not json") is None
    assert report.cached(json.dumps({"fps": 30})) is None


def test_notices_lead_with_what_to_look_at(result):
    # the left-hand sample bake: only that the left arm holds the rear of the head
    (only,) = result.report.notices()
    assert "cannot hold that side" in only
    walk = read_clip("cmu/cmu_131_01_start_walk_stop.bvh")
    as_reaction = pipeline.make_it_hurt(walk, read_clip("bandai/bandai_d2_walk_normal.bvh")).report
    notes = as_reaction.notices()
    assert notes[0].startswith("No hit found in the reaction clip")
    bad = report.PainReport.from_dict(dict(result.report.to_dict(), palm_error_max=0.05 * result.report.figure_height))
    assert any("palm misses the impact point by 8.5 cm" in n for n in bad.notices())


def test_the_report_says_which_clip_and_span_the_loop_is_made_from(result):
    rep = result.report
    fps = rep.fps
    a, b = rep.loop_range
    assert rep.loop_source == (f"the reaction clip, its {rep.loop_material}, {a / fps:.2f}-{b / fps:.2f} s")
    assert report.PainReport.from_json(rep.to_json()).loop_source == rep.loop_source


def test_an_idle_clip_is_named_in_the_report_with_its_span():
    """The loop made from an idle clip: the report names that clip and the seconds of it
    looped (the CMU take's standing end, 805..993 at 120 fps = 6.71-8.28 s)."""
    walk = read_clip("bandai/bandai_d2_walk_normal.bvh")
    stagger = read_clip("assimp/boxing_hit_stagger_fall_getup.bvh").frames(1980, 2151)
    idle = read_clip("cmu/cmu_131_01_start_walk_stop.bvh")
    rep = pipeline.make_it_hurt(walk, stagger, PainSettings(idle_range=(805, 993)), idle=idle).report
    assert rep.loop_material == "idle clip"
    name, span = rep.loop_source.split(", ")[0], rep.loop_source.split(", ")[1]
    assert name == f"idle clip {idle.name!r}" and idle.name
    first, last = (float(x) for x in span.removesuffix(" s of it").split("-"))
    assert abs(first - 805 / 120) < 1 / 30 + 1e-9 and abs(last - 993 / 120) < 1 / 30 + 1e-9
