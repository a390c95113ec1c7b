"""Fixtures of the diagram tests: a smoothly textured panel and the camera that renders it."""
import cv2
import pytest

from drake_vs.core import se3

from support import smooth_camera


@pytest.fixture(scope="module")
def smooth_scene(tmp_path_factory):
    """A panel painted with a smooth 1/f texture (nothing finer than 32 texels: 14 px here),
    0.6 x 0.43 m at the world origin, rendered by ``support.smooth_camera()``."""
    from drake_vs.diagrams.photometric import TexturedScene
    from drake_vs.perception.texture import pink_noise, write_panel_model
    folder = tmp_path_factory.mktemp("smooth")
    path = str(folder / "smooth.png")
    cv2.imwrite(path, pink_noise(600, 430, seed=3, finest_texels=32))
    return TexturedScene(smooth_camera(), write_panel_model(path, (0.6, 0.43), str(folder)), se3.pose([0, 0, 0]))
