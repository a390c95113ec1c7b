"""A camera rendered at the pose on its input: the free-flying camera's view."""
from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_vs.systems.frame_capture import RoiRenderer


class PoseCamera(LeafSystem):
    """Renders colour and depth through SceneGraph's ``QueryObject`` from the camera pose
    X_WC on its input, whenever the images are evaluated (the output depends on X_WC
    directly: in a diagram sampled every T the view at t_k is the pose at t_k; Drake's cache
    renders it once per pose).

    .. code-block:: yaml

        name: pose_camera
        input_ports:
        - X_WC          # abstract RigidTransform, the camera optical frame in the world
        - query         # SceneGraph's QueryObject
        output_ports:
        - color_image   # ImageRgba8U
        - depth_image   # ImageDepth32F, m (inf: no return)

    ``renderer``: a :class:`~drake_vs.systems.frame_capture.RoiRenderer` (its intrinsics,
    render engine name and clipping range; the full frame is rendered; a camera with lens
    distortion gets the pinhole render warped by its lens, see
    :class:`~drake_vs.perception.lens.LensWarp`)."""

    def __init__(self, renderer: RoiRenderer):
        super().__init__()
        self._renderer = renderer
        w, h = renderer.camera.width, renderer.camera.height
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._query = self.DeclareAbstractInputPort("query", AbstractValue.Make(QueryObject()))
        self._images = self.DeclareCacheEntry(
            "images", ValueProducer(allocate=AbstractValue.Make(object()).Clone, calc=self._CalcImages),
            {self.all_input_ports_ticket()})
        ticket = {self._images.ticket()}
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(ImageRgba8U(w, h)),
                                       self._CalcColor, ticket)
        self.DeclareAbstractOutputPort("depth_image", lambda: AbstractValue.Make(ImageDepth32F(w, h)),
                                       self._CalcDepth, ticket)

    def _CalcImages(self, context, value):
        value.set_value(self._renderer.render_at(self._query.Eval(context), self._X_WC.Eval(context)))

    def _CalcColor(self, context, output):
        output.get_mutable_value().mutable_data[:] = self._images.Eval(context)[0]

    def _CalcDepth(self, context, output):
        output.get_mutable_value().mutable_data[:] = self._images.Eval(context)[1]


__all__ = ["PoseCamera"]
