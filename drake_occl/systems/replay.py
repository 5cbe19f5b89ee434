"""Replaying recorded depth images through the station (docs/design.md, section 5.5).

The station is built with ``depth_source="recorded"``; a Simulator runs it while
the recording's frames are fed to its ``<camera>.depth_image`` inputs. Detection
ticks come at the scenario's camera rate from the first frame (time 0) to the
last; each tick uses each camera's latest frame at or before it. A camera whose
latest frame is older than the stale timeout (``STALE_FRAME_PERIODS`` frame
periods), or which has sent none yet, is given an image without a single
measurement: it sees nothing, and the tick names it as stale. With a plan, the
plan's time 0 is the recording's, the robots and intruders follow it, and the
guard decides before each motion on the latest tick's labels. Consecutive frames
more than ``MAX_FRAME_GAP_SECONDS`` apart are refused, naming both: the replay
would tick through the empty time.
"""

import dataclasses
from collections.abc import Callable

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.sensors import ImageDepth32F

from drake_occl.common.errors import InputError
from drake_occl.common.validation import MAX_FRAME_GAP_SECONDS
from drake_occl.config.layout import Layout
from drake_occl.config.layout_fit import check_layout
from drake_occl.config.plan import Plan
from drake_occl.config.scenario import Scenario, check_scenario
from drake_occl.perception.depth_camera import depth_image
from drake_occl.systems.path_guard import DEFAULT_MARGIN, GuardDecision
from drake_occl.systems.recording import DepthRecording
from drake_occl.systems.station import make_occlusion_cell
from drake_occl.systems.station_driver import SAME_INSTANT, StationDriver

# A camera whose latest frame is older than this many frame periods sees nothing.
STALE_FRAME_PERIODS = 5


@dataclasses.dataclass
class ReplayTick:
    """One detection tick: the statistics, the cameras that were stale, and the
    guard decisions made since the previous tick."""

    time: float
    covered_m3: float
    occluded_m3: float
    out_of_sight_m3: float
    uncovered_pct: float
    critical: dict[str, float]
    stale: list[str]
    decisions: list[GuardDecision]

    def as_dict(self, with_decisions: bool = True) -> dict:
        result = dataclasses.asdict(self)
        result["decisions"] = [d.as_dict() for d in self.decisions]
        if not with_decisions:
            del result["decisions"]
        return result


class Replay(StationDriver):
    """A recording replayed in a scenario's cell with a layout's cameras.

    ``diagram`` is the station with the plan's positions driving it and its
    ``<camera>.depth_image`` inputs exported; ``stale_after`` [s]; with
    ``keep_frames``, ``frames``: (time, labels) of every tick whose labels changed.
    The scenario and the layout are checked as their files were (check_scenario,
    check_layout).
    """

    def __init__(self, scenario: Scenario, layout: Layout, recording: DepthRecording,
                 plan: Plan | None = None, plan_source: object = "<plan>",
                 margin: float = DEFAULT_MARGIN, threshold: float = 0.0,
                 meshcat: Meshcat | None = None, keep_frames: bool = False) -> None:
        check_layout(layout, check_scenario(scenario, "Replay"), "Replay")
        self._recording = recording
        self._camera_names = [c.name for c in layout.cameras]
        self._period = 1.0 / scenario.camera.fps
        self._stale_after = STALE_FRAME_PERIODS * self._period
        # Without a plan an empty one holds the robots at their start poses.
        super().__init__(make_occlusion_cell(
            scenario, layout, depth_source="recorded", meshcat=meshcat,
            plan=plan if plan is not None else Plan(), plan_source=plan_source, margin=margin,
            threshold=threshold), "replay", keep_frames)
        # Per camera, an image of its sensor's detection size with no measurement anywhere.
        self._blank = {name: ImageDepth32F(model.width, model.height)
                       for name, model in zip(self._camera_names, self.detector.camera_models)}
        for blank in self._blank.values():
            blank.mutable_data[:] = 0.0

    @property
    def stale_after(self) -> float:
        """A camera whose latest frame is older than this sees nothing [s]."""
        return self._stale_after

    def run(self, on_tick: Callable[[ReplayTick], object] = lambda tick: None,
            ) -> list[ReplayTick]:
        """Replays every frame; calls ``on_tick`` with each ReplayTick as it is made."""
        latest: dict[str, tuple[float, np.ndarray]] = {}
        ticks: list[ReplayTick] = []

        def tick_until(time):
            while len(ticks) * self._period < time - SAME_INSTANT:
                ticks.append(self._tick(len(ticks), latest))
                on_tick(ticks[-1])
        last, previous = 0.0, None
        for time, camera, depth in self._recording.frames():
            if time - last > MAX_FRAME_GAP_SECONDS:
                raise InputError(
                    self._recording.source, self._recording.topics[camera],
                    f"camera '{camera}' has a frame at {time:.3f} s, {time - last:,.0f} s after "
                    f"the previous frame (camera '{previous}' at {last:.3f} s); at most "
                    f"{MAX_FRAME_GAP_SECONDS:g} s between frames, as the replay ticks through "
                    "every gap at the camera rate: split the bag at the gap")
            tick_until(time)
            latest[camera] = (time, depth)
            last, previous = time, camera
        tick_until(last + 2 * SAME_INSTANT)
        return ticks

    def _tick(self, k, latest) -> ReplayTick:
        time = k * self._period
        context = self.simulator.get_mutable_context()
        stale = []
        for name in self._camera_names:
            frame = latest.get(name)
            if frame is None or time - frame[0] > self._stale_after + SAME_INSTANT:
                stale.append(name)
                image = self._blank[name]
            else:
                image = depth_image(frame[1])
            self.diagram.GetInputPort(f"{name}.depth_image").FixValue(context, image)
        # The detector's event at ``time`` runs on these images; stop half a period on.
        decisions = self.advance_to(time + 0.5 * self._period)
        stats = self.coverage()
        return ReplayTick(
            time=round(time, 9), covered_m3=float(stats.covered_m3),
            occluded_m3=float(stats.occluded_m3), out_of_sight_m3=float(stats.out_of_sight_m3),
            uncovered_pct=float(stats.uncovered_pct),
            critical={name: float(v) for name, v in stats.critical.items()}, stale=stale,
            decisions=decisions)
