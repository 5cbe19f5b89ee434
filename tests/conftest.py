"""Shared helpers: small cells written as inline YAML, the way users write them."""

import textwrap

import pytest

from drake_occl.scenario import load_scenario

D435 = """\
camera:
  width: 640
  height: 480
  focal: !FovDegrees {x: 80, y: 58}
  z_near: 0.1
  z_far: 5.0
  renderer_class: !RenderEngineVtkParams {}
"""
DOWNSAMPLE = "downsample: [116, 87]\n"

BOX_SDF = """\
<?xml version="1.0"?>
<sdf version="1.9">
  <model name="box">
    <link name="base">
      <visual name="v"><geometry><box><size>{sx} {sy} {sz}</size></box></geometry></visual>
      <collision name="c"><geometry><box><size>{sx} {sy} {sz}</size></box></geometry></collision>
    </link>
  </model>
</sdf>
"""


@pytest.fixture
def write_cell(tmp_path):
    """write_cell(yaml, name=...) -> path of a scenario file in a fresh folder.

    The D435 camera and its 116x87 downsampling are added unless the text has
    ``camera:`` or ``downsample:`` blocks.
    """
    def write(text, name="cell.yaml"):
        text = textwrap.dedent(text)
        if "camera:" not in text:
            text += D435
        if "downsample:" not in text:
            text += DOWNSAMPLE
        path = tmp_path / name
        path.write_text(text)
        return path
    return write


@pytest.fixture
def load_cell(write_cell):
    """load_cell(yaml) -> a loaded Scenario."""
    return lambda text, **kw: load_scenario(write_cell(text), **kw)


@pytest.fixture
def box_model(tmp_path):
    """box_model(size) -> file name (relative to the cell folder) of a box SDF."""
    def write(size, name="box.sdf"):
        (tmp_path / name).write_text(BOX_SDF.format(sx=size[0], sy=size[1], sz=size[2]))
        return name
    return write
