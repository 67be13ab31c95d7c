"""The shared types validate where values are made and round-trip through JSON dicts."""

import json
import math

import pytest

from cye.types import (
    PRIMITIVE_TYPES,
    AreaCoverage,
    Goto,
    Move,
    Pose,
    Symbol,
    TaskRequest,
    Vacuum,
    primitive_from_dict,
    wrap_angle,
)


def test_primitives_round_trip_through_json():
    for p in (Goto(x=1.0, y=2.0), AreaCoverage(0, 0, 1, 1), Vacuum(on=True), Move(v=0.3)):
        assert primitive_from_dict(json.loads(json.dumps(p.to_dict()))) == p


def test_primitive_indices_follow_the_action_space_order():
    assert [cls.index for cls in PRIMITIVE_TYPES] == list(range(len(PRIMITIVE_TYPES)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_parameters_are_rejected_with_the_field_named(bad):
    with pytest.raises(ValueError, match=r"Goto\.y must be finite"):
        Goto(x=1.0, y=bad)


def test_wrong_types_are_rejected():
    with pytest.raises(TypeError, match="Goto.x must be a number"):
        Goto(x="one", y=2.0)
    with pytest.raises(TypeError, match="Vacuum.on must be a bool"):
        Vacuum(on=1)


def test_unknown_kinds_and_fields_are_rejected():
    with pytest.raises(ValueError, match="unknown primitive kind"):
        primitive_from_dict({"kind": "fly"})
    with pytest.raises(ValueError, match="unknown field"):
        primitive_from_dict({"kind": "goto", "x": 1, "y": 2, "z": 3})


def test_symbols_are_timed_and_immutable():
    s = Symbol("gesture", "point", 1.0, 1.5, source="right", params={"x": 1.0, "y": 2.0})
    assert s.params["x"] == 1.0
    with pytest.raises(TypeError):
        s.params["x"] = 3.0  # type: ignore[index]
    with pytest.raises(ValueError, match="must not precede"):
        Symbol("word", "stop", 2.0, 1.0)


def test_task_requests_need_an_integer_priority():
    with pytest.raises(TypeError, match="priority"):
        TaskRequest("stop", {}, priority=1.5, time=0.0)  # type: ignore[arg-type]


def test_pose_and_angle_wrapping():
    with pytest.raises(ValueError, match="Pose.theta"):
        Pose(0.0, 0.0, math.nan)
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
