"""Numeric options: NaN, infinity and values that ask for unbounded work are refused by argparse
with one line, before anything runs; argparse's own errors are one line too."""
from __future__ import annotations

import pytest

from helpers import ROOT, run_cli
from installation.cli import build_parser

CLIP = str(ROOT / "fixtures" / "clips" / "pendulum.avi")


def refused(capsys, *argv: str) -> str:
    """The one stderr line with which the command line refuses ``argv`` (exit code 2)."""
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(list(argv))
    assert exc.value.code == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("argv, option", [
    (("analyze", CLIP, "--sigma", "inf"), "--sigma"),
    (("analyze", CLIP, "--sigma-multiple", "inf"), "--sigma-multiple"),
    (("analyze", CLIP, "--target", "0:20", "--target-weight", "inf"), "--target-weight"),
    (("analyze", CLIP, "--p", "nan"), "--p"),
    (("analyze", CLIP, "--alpha", "nan"), "--alpha"),
    (("synth", CLIP, "--frames", "10", "--feather", "nan"), "--feather"),
    (("run", "--config", "gallery.toml", "--seconds", "nan"), "--seconds"),
    (("play", CLIP, "--seconds", "inf"), "--seconds"),
    (("demo", "--seconds", "nan"), "--seconds"),
    (("record", "--source", "replay:x.avi", "--seconds", "nan"), "--seconds"),
    (("controllers", "--record", "x.jsonl", "--seconds", "inf"), "--seconds"),
])
def test_nan_and_infinity_are_refused(capsys, argv, option):
    line = refused(capsys, *argv)
    assert f"argument {option}:" in line and "not a finite number" in line


@pytest.mark.parametrize("argv, option", [
    (("synth", CLIP, "--frames", "99999999999999"), "--frames"),
    (("synth", CLIP, "--frames", "10", "--feather", "1e9"), "--feather"),
    (("synth", CLIP, "--frames", "10", "--crossfade", "100000000"), "--crossfade"),
    (("analyze", CLIP, "--feature-width", "100000000"), "--feature-width"),
    (("analyze", CLIP, "--target", "5:20", "--target-weight", "-5"), "--target-weight"),
    (("synth", CLIP, "--frames", "10", "--seed", "-1"), "--seed"),
    (("record", "--source", "replay:x.avi", "--frames", "0"), "--frames"),
])
def test_unbounded_work_is_refused(capsys, argv, option):
    line = refused(capsys, *argv)
    assert f"argument {option}:" in line and "out of range; it must be" in line


def test_values_in_range_still_parse():
    args = build_parser().parse_args(["synth", CLIP, "--frames", "1000000", "--feather", "256",
                                      "--alpha", "0.99", "--sigma", "1e-3"])
    assert (args.frames, args.feather, args.alpha, args.sigma) == (1_000_000, 256.0, 0.99, 1e-3)


def test_argparse_errors_are_one_line(capsys):
    assert "the following arguments are required: clip" in refused(capsys, "analyze")
    assert "invalid choice: 'nope'" in refused(capsys, "nope")
    assert "installation synth --help" in refused(capsys, "synth", CLIP)


def test_refused_before_any_work_through_the_entry_point():
    res = run_cli("synth", CLIP, "--frames", "99999999999999", timeout=60)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1 and "--frames" in lines[0], res.stderr



CONFIG_SETTINGS = ("feature_width", "taps", "p", "alpha", "jump_rate", "sigma_multiple",
                   "min_gap")


@pytest.mark.parametrize("name", CONFIG_SETTINGS)
def test_a_method_setting_has_one_bound_on_the_command_line_in_the_config_and_the_core(
        capsys, name):
    """Just past either end of a setting's bounds, the option, the [texture] key and
    TextureParams all refuse the value, and just inside all take it."""
    from installation.runtime.config import ConfigError, parse_config
    from installation.texture.analysis import TextureParams
    from installation.texture.settings import SETTINGS
    bounds = SETTINGS[name]
    flag = f"--{name.replace('_', '-')}"
    ends = [(bounds.low, bounds.above, -1), (bounds.high, bounds.below, +1)]
    for end, open_end, out in ends:
        if end is None:
            continue
        step = 1 if bounds.kind is int else 1e-3 * max(1.0, abs(end))
        outside = end if open_end else end + out * step
        inside = end - out * step if open_end else end
        outside, inside = bounds.kind(outside), bounds.kind(inside)
        assert flag in refused(capsys, "analyze", CLIP, flag, str(outside))
        with pytest.raises(ConfigError):
            parse_config(f"[texture]\n{name} = {outside!r}", "g.toml")
        with pytest.raises(ValueError):
            TextureParams(**{name: outside}).validate()
        args = build_parser().parse_args(["analyze", CLIP, flag, str(inside)])
        assert getattr(args, name) == inside
        assert getattr(parse_config(f"[texture]\n{name} = {inside!r}", "g.toml").texture_params(),
                       name) == inside


@pytest.mark.parametrize("value", ["x", "-1", "1.5", ""])
def test_a_steer_region_that_is_no_region_number_is_refused(capsys, value):
    """Once a controller steered, a word was int()'s ValueError with a traceback."""
    line = refused(capsys, "synth", CLIP, "--frames", "5", "--steer-region", value)
    assert f"argument --steer-region: {value!r} is neither a region's number nor all" in line
    assert build_parser().parse_args(["synth", CLIP, "--frames", "5", "--steer-region",
                                      "2"]).steer_region == 2
