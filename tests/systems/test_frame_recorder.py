"""FrameRecorder: one stored frame per new image, scaled, with its corners; 'ends' keeps two;
the memory budget thins the frames evenly instead of growing."""
import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from drake_vs.systems.frame_recorder import FrameRecorder, FrameRecording, stored_size

W, H = 64, 48
FPS = 30.0
DELAY = 0.01                  # a frame captured at k / FPS appears DELAY later


class FakeCamera(LeafSystem):
    """Frame k (captured at k / FPS, shown from k / FPS + DELAY): every pixel k, image_time
    k / FPS (NaN before the first frame), corners (k, 2k, ...)."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(ImageRgba8U(W, H)),
                                       self._image)
        self.DeclareVectorOutputPort("image_time", 1, self._time)
        self.DeclareVectorOutputPort("corners", 8, self._corners)

    @staticmethod
    def frame(context) -> int:
        return math.floor((context.get_time() - DELAY) * FPS + 1e-9)

    def _image(self, context, value):
        image = ImageRgba8U(W, H)
        image.mutable_data[:] = max(self.frame(context), 0) % 256
        value.set_value(image)

    def _time(self, context, out):
        k = self.frame(context)
        out.SetFromVector([k / FPS if k >= 0 else math.nan])

    def _corners(self, context, out):
        out.SetFromVector(float(self.frame(context)) * np.arange(1, 9))


def record(t_end: float, recording: FrameRecording, period: float = 1.0 / FPS, offset: float = 0.015):
    builder = DiagramBuilder()
    cam = builder.AddSystem(FakeCamera())
    rec = builder.AddSystem(FrameRecorder(W, H, 4, period=period, offset=offset, recording=recording))
    for name in ("color_image", "image_time", "corners"):
        builder.Connect(cam.GetOutputPort(name), rec.GetInputPort(name))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(t_end)
    return rec, rec.frames(rec.GetMyContextFromRoot(sim.get_context())), sim


def test_one_frame_per_new_image_with_its_corners():
    _, frames, _ = record(1.0, FrameRecording(scale=1.0))
    # events at 0.015 + k / 30 <= 1.0: 30 of them, each after a new frame
    assert len(frames) == 30 and frames.frames_seen == 30 and frames.stride == 1
    k = np.arange(30)
    np.testing.assert_allclose(frames.image_times, k / FPS, atol=1e-12)
    np.testing.assert_allclose(frames.times, 0.015 + k / FPS, atol=1e-12)
    np.testing.assert_allclose(frames.corners, k[:, None] * np.arange(1, 9))
    for i, image in enumerate(frames.images):
        assert image.shape == (H, W, 3) and image.dtype == np.uint8 and np.all(image == i)


def test_a_faster_event_stores_each_image_once_and_none_before_the_first():
    _, frames, _ = record(0.5, FrameRecording(scale=1.0), period=0.004, offset=0.0)
    assert len(frames) == len(set(frames.image_times)) == 15
    assert frames.image_times[0] == 0.0


def test_frames_are_scaled_and_coordinates_follow():
    _, frames, _ = record(0.2, FrameRecording(scale=0.5))
    assert stored_size((W, H), 0.5) == (32, 24) == frames.size
    assert frames.images[0].shape == (24, 32, 3)
    # pixel centres: (0, 0) -> (-0.25, -0.25); (W - 1, H - 1) -> (W/2 - 0.75, ...)
    np.testing.assert_allclose(frames.to_stored([[0.0, 0.0], [W - 1.0, H - 1.0]]),
                               [[-0.25, -0.25], [W / 2 - 0.75, H / 2 - 0.75]])


def test_ends_keeps_the_first_and_the_latest():
    _, frames, _ = record(1.0, FrameRecording(scale=1.0, keep="ends"))
    assert len(frames) == 2 and frames.frames_seen == 30
    np.testing.assert_allclose(frames.image_times, [0.0, 29 / FPS])
    assert np.all(frames.images[1] == 29)


def test_the_memory_budget_thins_evenly_and_holds():
    one = H * W * 3
    _, frames, _ = record(2.0, FrameRecording(scale=1.0, max_bytes=10 * one))
    assert frames.frames_seen == 60
    assert len(frames) <= 10 and sum(i.nbytes for i in frames.images) <= 10 * one
    assert frames.stride == 8                     # 60 frames / 8 -> 8 kept (0, 8, ..., 56)
    idx = np.round(frames.image_times * FPS).astype(int)
    np.testing.assert_array_equal(idx, np.arange(0, 60, 8))


def test_context_copies_are_independent():
    rec, frames, sim = record(0.2, FrameRecording(scale=1.0))
    root_clone = sim.get_context().Clone()
    n = len(rec.frames(rec.GetMyContextFromRoot(root_clone)))
    sim.AdvanceTo(0.5)
    assert len(rec.frames(rec.GetMyContextFromRoot(root_clone))) == n == len(frames)
    assert len(rec.frames(rec.GetMyContextFromRoot(sim.get_context()))) > n


def test_bad_recordings_are_refused():
    for kwargs in ({"scale": 0.0}, {"scale": 1.5}, {"keep": "some"}, {"max_bytes": 0}):
        with pytest.raises(ValueError):
            FrameRecording(**kwargs)
