"""Files a person names on the command line or in the config: region files of any shape, plot
paths OpenCV cannot write, and --out written under exactly the name given."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from helpers import ROOT, run_cli
from installation.commands.plot import write_image
from installation.regions.mask_files import MAX_REGIONS, regions_from_config

SIZE = (160, 120)
CLIP = str(ROOT / "fixtures" / "clips" / "pendulum.avi")
SQUARE = [[10, 10], [50, 10], [50, 50], [10, 50]]


def refused(tmp_path, text: str, suffix: str = ".json") -> str:
    path = tmp_path / f"regions{suffix}"
    path.write_text(text)
    with pytest.raises(ValueError) as exc:
        regions_from_config(str(path), SIZE)
    message = str(exc.value)
    assert message.startswith(str(path)) and "\n" not in message, message
    return message


def test_a_region_file_that_is_a_list(tmp_path):
    assert "'regions' list at the top level" in refused(tmp_path, json.dumps([{"polygon": SQUARE}]))


def test_a_region_file_nested_too_deeply(tmp_path):
    assert "nested too deeply" in refused(tmp_path, "[" * 100_000 + "]" * 100_000)
    deep_toml = "regions = " + "[" * 100_000 + "]" * 100_000 + "\n"
    assert "nested too deeply" in refused(tmp_path, deep_toml, ".toml")


@pytest.mark.parametrize("polygon", [
    [[10, 10], [1e30, 10], [50, 50]],
    [[10, 10], [2**40, 10], [50, 50]],
    [[10, 10], [-10_000, 10], [50, 50]],
])
def test_huge_coordinates(tmp_path, polygon):
    message = refused(tmp_path, json.dumps({"regions": [{"polygon": polygon}]}))
    assert "regions[0]: polygon points must lie within the 160x120 picture" in message


@pytest.mark.parametrize("entry", [[1, 2], "square", {"polygon": [[1, "a"], [2, 3], [4, 5]]},
                                   {"polygon": [[1, 2, 3]] * 3}, {"mask": 5}])
def test_malformed_entries(tmp_path, entry):
    message = refused(tmp_path, json.dumps({"regions": [{"polygon": SQUARE}, entry]}))
    assert "regions[1]:" in message


def test_thousands_of_polygons(tmp_path):
    message = refused(tmp_path, json.dumps({"regions": [{"polygon": SQUARE}] * 5000}))
    assert f"5000 regions; at most {MAX_REGIONS}" in message


def test_not_json_names_the_file(tmp_path):
    assert "not valid JSON" in refused(tmp_path, "{regions: ")


def test_a_polygon_may_reach_past_the_edges(tmp_path):
    path = tmp_path / "regions.json"
    path.write_text(json.dumps({"regions": [{"polygon": [[-20, -20], [80, -20], [80, 200]]},
                                            {"polygon": SQUARE}] * (MAX_REGIONS // 2)}))
    regions = regions_from_config(str(path), SIZE)
    assert len(regions) == MAX_REGIONS and regions[0].mask[0, 0] and regions[1].mask[30, 30]


@pytest.mark.parametrize("name, expected", [("plot.xyz", "unknown image type"),
                                            ("folder", "not a regular file"),
                                            ("fifo.png", "not a regular file")])
def test_plot_paths_opencv_cannot_write(tmp_path, name, expected):
    path = tmp_path / name
    if name == "folder":
        path.mkdir()
    elif name == "fifo.png":
        os.mkfifo(path)  # cv2.imwrite would block on it forever
    with pytest.raises(ValueError, match=expected):
        write_image(str(path), np.zeros((8, 8, 3), np.uint8))


def test_analyze_refuses_the_plot_path_in_one_line_and_before_the_analysis(tmp_path):
    res = run_cli("analyze", CLIP, "--plot", "/dev/null", "--out", str(tmp_path / "g"))
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and lines == ["installation analyze: error: /dev/null: not a "
                                             "regular file (a folder, a device or a pipe); give "
                                             "a file name ending in .png"], res.stderr
    assert not (tmp_path / "g").exists()


def test_out_is_written_under_the_name_given(tmp_path):
    res = run_cli("analyze", CLIP, "--out", str(tmp_path / "graph"))
    assert res.returncode == 0, res.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["graph"]
    assert np.load(tmp_path / "graph")["src"].dtype == np.int32


@pytest.mark.parametrize("spec", [",", ",,"])
def test_a_mask_list_naming_no_mask_is_refused(spec):
    """It gave no region at all, which synth played as none and regions listed as nothing."""
    with pytest.raises(ValueError, match=f"{spec!r} names no mask; give PNG masks"):
        regions_from_config(spec, SIZE)
