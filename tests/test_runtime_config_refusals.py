"""The gallery config refuses what no installation means: NaN and infinity anywhere, sizes no
display has, and files nested too deeply to read, each as one line naming the key."""
from __future__ import annotations

import pytest

from helpers import run_cli
from installation.runtime.config import ConfigError, parse_config


def only_problem(text: str) -> str:
    with pytest.raises(ConfigError) as exc:
        parse_config(text, "g.toml")
    assert len(exc.value.problems) == 1, exc.value.problems
    return exc.value.problems[0]


@pytest.mark.parametrize("section, key, value", [
    ("texture", "p", "inf"), ("texture", "p", "nan"), ("texture", "alpha", "nan"),
    ("texture", "sigma_multiple", "inf"), ("recording", "seconds", "nan"),
    ("camera", "fps", "inf"), ("attract", "idle_seconds", "inf"),
    ("supervision", "heartbeat_seconds", "nan"),
])
def test_nan_and_infinity_are_refused(section, key, value):
    line = only_problem(f"[{section}]\n{key} = {value}\n")
    assert line.startswith(f"g.toml: {section}.{key}: must be a finite number, not {value}")


@pytest.mark.parametrize("text, key, bound", [
    ("[display]\nsize = [100000, 1080]", "display.size[0]", "at most 8192"),
    ("[camera]\nheight = 50000", "camera.height", "at most 8192"),
    ("[texture]\nfeather = 1e9", "texture.feather", "at most 256"),
    ("[texture]\np = 1000", "texture.p", "at most 8"),
])
def test_sizes_and_work_are_bounded(text, key, bound):
    line = only_problem(text)
    assert line.startswith(f"g.toml: {key}: must be {bound}"), line


def test_the_largest_allowed_values_still_load():
    config = parse_config("[display]\nsize = [7680, 4320]\n[texture]\nfeather = 256\np = 8\n",
                          "g.toml")
    assert config.display.size == (7680, 4320) and config.texture.feather == 256


def test_deeply_nested_toml_is_one_line(tmp_path):
    line = only_problem("regions = " + "[" * 50_000 + "]" * 50_000 + "\n")
    assert line.startswith("g.toml: arrays or tables nested too deeply")
    path = tmp_path / "deep.toml"
    path.write_text("[texture]\nx = " + "[" * 50_000 + "]" * 50_000 + "\n")
    res = run_cli("run", "--config", str(path), "--seconds", "1", timeout=60)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1 and "nested too deeply" in lines[0], res.stderr


@pytest.mark.parametrize("content, words", [
    ('{"regions": [{"polygon": [[0, 0], [10, 0], [0, "x"]]}]}', "a polygon needs at least three"),
    ('{"regions": [{"mask": "missing.png"}]}', "missing.png: not a readable PNG mask"),
    ('{"regions": [{"polygon": [[0, 0], [10, 0], [0, 10]], "mode": "fog"}]}', "mode must be"),
    ('{"regions": [{"points": []}]}', "each region needs 'mask'"),
    ("not json", "not valid JSON"),
])
def test_a_region_file_that_cannot_play_is_refused_at_start(tmp_path, content, words):
    """It was found only once a visitor clip was analysed, and every clip then could not play
    as a texture; now the start's device and file checks read it as a clip would."""
    from installation.runtime.ops.checks import check_devices
    regions = tmp_path / "regions.json"
    regions.write_text(content)
    config = parse_config(f'[texture]\nregions = "{regions}"\n[display]\noutput = "headless"\n'
                          f'[library]\nstore = "{tmp_path / "store"}"\n'
                          f'[logging]\npath = "{tmp_path / "log.jsonl"}"\n'
                          '[controller]\ndevice = "none"\n', "g.toml")
    problems = [str(p) for p in check_devices(config) if p.key == "texture.regions"]
    assert len(problems) == 1 and words in problems[0], problems
    regions.write_text('{"regions": [{"polygon": [[0, 0], [10, 0], [0, 10]]}]}')
    assert not [p for p in check_devices(config) if p.key == "texture.regions"]
