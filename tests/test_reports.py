"""drake-occl report: Table I of the paper for a set of layouts."""

import json

import pytest

from drake_occl.cli import main

LAYOUTS = {
    "good": "cameras:\n"
            "  - {name: a, position: [0, 0, 1.8], yaw_deg: 45, pitch_deg: 40}\n"
            "  - {name: b, position: [2, 2, 1.8], yaw_deg: -135, pitch_deg: 40}\n",
    "one": "cameras: [{name: a, position: [2, 0, 1.8], yaw_deg: 135, pitch_deg: 35}]\n",
}


@pytest.fixture
def files(write_cell, optimization_cell_yaml, tmp_path):
    cell = write_cell(optimization_cell_yaml())
    layouts = []
    for name, text in LAYOUTS.items():
        (tmp_path / f"{name}.yaml").write_text(text)
        layouts += ["--layout", str(tmp_path / f"{name}.yaml")]
    return str(cell), layouts


def run(capsys, *args):
    status = main(["report", *args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_report_matches_detect_and_adds_unseen_random_poses(files, capsys):
    cell, layouts = files
    status, out, _ = run(capsys, cell, *layouts, "--random-poses", "3", "--json")
    assert status == 0
    report = json.loads(out)
    assert report["random_poses"] == {"count": 3, "seed": 2024}
    for row, layout in zip(report["layouts"], layouts[1::2]):
        assert row["file"] == layout
        main(["detect", cell, "--layout", layout, "--json"])
        detected = json.loads(capsys.readouterr().out)
        for scenario in detected["scenarios"]:
            mine = row["scenarios"][scenario["name"]]
            assert mine["uncovered_pct"] == scenario["uncovered_pct"]
            assert mine["uncovered_m3"] == pytest.approx(scenario["uncovered_m3"])
        assert set(row["scenarios"]) == {"ready", "moving", "random"}
    good, one = (row["scenarios"]["random"]["uncovered_pct"] for row in report["layouts"])
    assert good < one  # two cameras facing each other beat one


def test_random_poses_follow_the_seed(files, capsys):
    cell, layouts = files
    figures = []
    for seed in ("5", "5", "6"):
        _, out, _ = run(capsys, cell, *layouts[:2], "--random-poses", "2", "--seed", seed, "--json")
        figures.append(json.loads(out)["layouts"][0]["scenarios"]["random"]["uncovered_m3"])
    assert figures[0] == figures[1] != figures[2]


def test_text_and_markdown_tables(files, capsys):
    cell, layouts = files
    status, out, _ = run(capsys, cell, *layouts, "--random-poses", "2", "--markdown")
    lines = out.strip().splitlines()
    assert status == 0 and len(lines) == 2 + 2
    assert lines[0].startswith("| layout | cameras | ready m3 | ready % | moving m3")
    assert lines[0].rstrip().endswith("random m3 | random % |")
    status, out, _ = run(capsys, cell, *layouts, "--random-poses", "0")
    assert status == 0 and "random" not in out and len(out.strip().splitlines()) == 3


def test_bad_input(files, capsys):
    cell, layouts = files
    status, _, err = run(capsys, cell, *layouts, "--random-poses", "-1")
    assert status == 2 and "--random-poses: must be at least 0, got -1" in err


def test_a_cell_without_robots_needs_no_random_poses(write_cell, tmp_path, capsys):
    cell = str(write_cell("""
        workspace: {min: [0, 0, 0], max: [1, 1, 1], voxel_size: 0.1}
        scenarios: [{name: empty, poses: [{}]}]
        """))
    layout = tmp_path / "layout.yaml"
    layout.write_text(LAYOUTS["one"])
    status, _, err = run(capsys, cell, "--layout", str(layout))
    assert status == 2 and "pass --random-poses 0" in err
    status, out, _ = run(capsys, cell, "--layout", str(layout), "--random-poses", "0")
    assert status == 0 and "empty %" in out
