"""The controller spec is parsed in one module: the command line's lenient form and the
config's exact one, and what the machine lacks for a spec."""
from __future__ import annotations

import pytest

from installation.controllers.device_spec import (
    ControllerSpec,
    ControllerSpecError,
    controller_problem,
    parse_controller_spec,
)


def test_the_command_line_form():
    assert parse_controller_spec(None) == ControllerSpec("none")
    assert parse_controller_spec(" AUTO ") == ControllerSpec("auto")
    assert parse_controller_spec("hidraw:/dev/hidraw3") == ControllerSpec("hidraw", "/dev/hidraw3")
    assert parse_controller_spec("replay:a b.jsonl") == ControllerSpec("replay", "a b.jsonl")
    with pytest.raises(ControllerSpecError, match="use none, auto, hidraw:/dev/hidrawN"):
        parse_controller_spec("joystick")


@pytest.mark.parametrize("text", ["AUTO", "auto ", "hidraw:hidraw3", "replay:", "joystick"])
def test_the_config_takes_only_the_exact_form(text):
    with pytest.raises(ControllerSpecError):
        parse_controller_spec(text, strict=True)


def test_what_the_machine_lacks(tmp_path):
    assert controller_problem(ControllerSpec("auto")) is None
    assert "does not exist" in controller_problem(ControllerSpec("hidraw", str(tmp_path / "x")))
    assert "no recording at" in controller_problem(ControllerSpec("replay", str(tmp_path / "y")))
    (tmp_path / "y").write_text("")
    assert controller_problem(ControllerSpec("replay", str(tmp_path / "y"))) is None
