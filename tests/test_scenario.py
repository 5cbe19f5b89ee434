import pytest

from drake_occl.errors import InputError
from drake_occl.model_packages import models_dir
from drake_occl.scenario import load_scenario

ARM = "package://drake_occl_models/industrial_arm.sdf"


def test_default_cell_loads():
    from pathlib import Path
    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / "three_arm_cell.yaml")
    assert [s.name for s in scenario.scenarios] == ["ready", "one_moves", "all_move"]
    assert scenario.camera.focal.x == 80 and scenario.camera.focal.y == 58
    assert scenario.downsample == [116, 87] and scenario.placement.height == 2.28
    assert scenario.critical_regions


def test_model_files_by_package_absolute_and_relative_path(load_cell, box_model):
    box = box_model([0.1, 0.1, 0.1])
    absolute = (models_dir() / "table.sdf").as_uri()
    scenario = load_cell(f"""
        directives:
          - add_model: {{name: a, file: {ARM}}}
          - add_model: {{name: t, file: "{absolute}"}}
          - add_model: {{name: b, file: {box}}}
        """)
    files = [d.add_model.file for d in scenario.directives]
    assert files[0] == ARM and files[1] == absolute
    assert files[2].startswith("file:///") and files[2].endswith("/box.sdf")


def test_voxel_size_override(load_cell):
    assert load_cell("workspace: {voxel_size: 0.1}\n", voxel_size=0.02).workspace.voxel_size == 0.02


@pytest.mark.parametrize("text, field, words", [
    ("bogus: 1\n", None, "unknown"),
    ("workspace: {min: [0, 0, 0], max: [1, 1, 1], voxel_size: -0.1}\n",
     "workspace.voxel_size", "positive"),
    ("workspace: {min: [0, 0], max: [1, 1, 1]}\n", "workspace.min", "3 numbers"),
    ("workspace: {voxel_size: fine}\n", "workspace", "float"),
    ("critical_regions: [{name: r, min: [0, 0, 0], max: [2, 1, 1]}]\n",
     "critical_regions[0]", "outside the work space"),
    ("directives: [{add_model: {name: a, file: missing.sdf}}]\n",
     "directives[0].add_model.file", "no such model file"),
    ("downsample: [1000, 87]\n", "downsample", "width"),
    ("placement: {count: 0}\n", "placement.count", "at least one camera"),
    ("placement: {x: [3, 1]}\n", "placement.x", "min <= max"),
    ("scenarios: [{name: s, poses: [nowhere]}]\n", "scenarios[0].poses[0]", "unknown pose"),
    ("scenarios: [{name: s, aggregate: best, poses: [{}]}]\n", "scenarios[0].aggregate", "worst"),
    ("scenarios: [{name: s}]\n", "scenarios[0]", "no poses"),
    ("scenarios: [{name: s, random: {moving: two}}]\n", "scenarios[0].random.moving", "one"),
])
def test_bad_values_name_file_and_field(write_cell, text, field, words):
    path = write_cell(text)
    with pytest.raises(InputError) as error:
        load_scenario(path)
    message = str(error.value)
    assert str(path) in message and words in message
    if field is not None:
        assert error.value.field == field
    else:
        assert "bogus" in message


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.yaml")
