"""Placing the targets in a scene: the tag36h11 marker, the printed plate and the textured
panel registered as visual geometry with a MultibodyPlant or a SceneGraph.

The model files (textures, OBJ / MTL quads, SDFormat wrappers) come from perception, which
generates them without a scene: :func:`drake_vs.perception.tag.write_tag_model`,
:func:`drake_vs.perception.plate.write_plate_model` and
:func:`drake_vs.perception.texture.write_panel_model`; frames and sizes are documented
there.  Every quad here gets the illustration and perception roles (RgbdSensor /
RenderEngineVtk render it; the colour is the texture's, MTL ``map_Kd``) and no collision
geometry.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.geometry import (GeometryFrame, GeometryInstance, IllustrationProperties, MakeRenderEngineVtk, Mesh,
                              PerceptionProperties, RenderEngineVtkParams, RenderLabel, Rgba, SceneGraph, Sphere)
from pydrake.math import RigidTransform
from pydrake.multibody.tree import SpatialInertia, UnitInertia

from drake_vs.perception.plate import PlateFiles
from drake_vs.perception.tag import TagFiles, plate_side, tag_corners_O, write_tag_model
from drake_vs.perception.texture import PanelFiles
from drake_vs.systems.target_motion import TargetMotion


# --- textured quads ----------------------------------------------------------------------------

def textured_quad(obj_path: str, X_PO, name: str):
    """A ``GeometryInstance`` of the textured OBJ quad ``obj_path`` at X_PO with the
    illustration and perception roles.  The colour comes from the texture (MTL ``map_Kd``),
    so no ("phong", "diffuse") is set."""
    g = GeometryInstance(X_PO, Mesh(obj_path, 1.0), name)
    g.set_illustration_properties(IllustrationProperties())
    g.set_perception_properties(PerceptionProperties())
    return g



# --- the tag -----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class AddedTag:
    """What :func:`add_tag` registered."""

    geometry_id: object          # pydrake.geometry.GeometryId
    files: TagFiles
    body: object = None          # the tag's own RigidBody when floating=True, else None
    source_id: object = None     # SceneGraph source id (SceneGraph-only route)

    @property
    def size(self) -> float:
        return self.files.size

    def corners_O(self) -> np.ndarray:
        """(4, 3) marker corners in the tag frame O, ``cv2.aruco`` order."""
        return tag_corners_O(self.files.size)


def tag_geometry_instance(files: TagFiles, X_PO, name: str):
    """A ``GeometryInstance`` of the tag quad at X_PO (:func:`textured_quad`)."""
    return textured_quad(files.obj, X_PO, name)


def add_tag(plant, scene_graph, X_WO, size: float, tag_id: int = 0, name: str = "tag", *,
            body=None, floating: bool = False, label=None, cache_dir: str | None = None,
            pixels_per_cell: int = 8, quiet_zone_cells: int = 1) -> AddedTag:
    """Add a tag36h11 marker of marker side ``size`` (m) to a scene; returns an :class:`AddedTag`.

    Routes:

    * ``plant`` given (a MultibodyPlant registered with a SceneGraph, not yet
      finalised; ``scene_graph`` is then unused and may be None):

      - default: the visual is welded to the world body at ``X_WO`` (anchored);
      - ``body=some_body``: welded to that body, and ``X_WO`` is read as X_BO,
        the pose of O in the body frame;
      - ``floating=True``: a new rigid body ``name`` (10 g) carrying the tag, with
        default free-body pose ``X_WO`` (its body frame is O).

    * ``plant`` None: registered directly in ``scene_graph`` as anchored geometry at
      ``X_WO`` (under a new source ``name``).

    Perception properties are set (the texture is the material), so RgbdSensor /
    RenderEngineVtk render it.  ``label`` (an int or RenderLabel) sets the render
    label; by default the plant assigns its own, and the SceneGraph route uses
    ``RenderLabel.kDontCare``.  Files go to ``cache_dir`` (default
    :data:`drake_vs.perception.tag.DEFAULT_CACHE_DIR`).
    """
    files = write_tag_model(tag_id, size, cache_dir, pixels_per_cell=pixels_per_cell,
                            quiet_zone_cells=quiet_zone_cells)
    X_WO = X_WO if isinstance(X_WO, RigidTransform) else RigidTransform(X_WO)

    if plant is not None:
        if floating and body is not None:
            raise ValueError("give either body= or floating=True, not both")
        if floating:
            m = 0.01
            a = plate_side(size, quiet_zone_cells)
            G = UnitInertia.SolidBox(a, a, 1e-3)
            tag_body = plant.AddRigidBody(name, SpatialInertia(m, np.zeros(3), G))
            g = tag_geometry_instance(files, RigidTransform(), name)
            _set_label(g, label)
            gid = plant.RegisterVisualGeometry(tag_body, g)
            plant.SetDefaultFloatingBaseBodyPose(tag_body, X_WO)
            return AddedTag(gid, files, body=tag_body)
        parent = body if body is not None else plant.world_body()
        g = tag_geometry_instance(files, X_WO, name)
        _set_label(g, label)
        gid = plant.RegisterVisualGeometry(parent, g)
        return AddedTag(gid, files)

    if scene_graph is None:
        raise ValueError("add_tag needs a plant or a scene_graph")
    source_id = scene_graph.RegisterSource(name)
    g = tag_geometry_instance(files, X_WO, name)
    _set_label(g, label if label is not None else RenderLabel.kDontCare)
    gid = scene_graph.RegisterAnchoredGeometry(source_id, g)
    return AddedTag(gid, files, source_id=source_id)


def _set_label(g, label) -> None:
    if label is None:
        return
    props = g.perception_properties()
    props.AddProperty("label", "id", label if isinstance(label, RenderLabel) else RenderLabel(int(label)))
    g.set_perception_properties(props)


def add_moving_tag(builder, scene_graph, X_WO0, size: float, tag_id: int, motion,
                   name: str = "moving_tag"):
    """Register a tag on its own SceneGraph frame, driven by a
    :class:`~drake_vs.systems.target_motion.TargetMotion` (added to ``builder`` as
    ``<name>_motion`` and returned)."""
    files = write_tag_model(tag_id, size)
    source_id = scene_graph.RegisterSource(name)
    frame_id = scene_graph.RegisterFrame(source_id, GeometryFrame(name))
    scene_graph.RegisterGeometry(source_id, frame_id, tag_geometry_instance(files, RigidTransform(), name))
    mover = builder.AddNamedSystem(f"{name}_motion", TargetMotion(frame_id, X_WO0, motion))
    builder.Connect(mover.get_output_port(), scene_graph.get_source_pose_port(source_id))
    return mover


# --- the printed plate -------------------------------------------------------------------------

def add_plate(plant, X_WO, files: PlateFiles, name: str = "plate"):
    """Weld the plate's quad to the world at X_WO (the tag frame O's pose), visual only
    (illustration and perception); returns its GeometryId."""
    return plant.RegisterVisualGeometry(plant.world_body(), textured_quad(files.obj, X_WO, name))


# --- a ball over the plate ----------------------------------------------------------------------

def ball_geometry(X_WS, radius: float, name: str):
    """A ``GeometryInstance`` of a black ball (a ``Sphere`` of ``radius`` m at X_WS) with the
    illustration and perception roles: a !Sphere feature measured on the images."""
    g = GeometryInstance(RigidTransform(X_WS), Sphere(float(radius)), name)
    props = PerceptionProperties()
    props.AddProperty("phong", "diffuse", Rgba(0.0, 0.0, 0.0, 1.0))
    g.set_perception_properties(props)
    look = IllustrationProperties()
    look.AddProperty("phong", "diffuse", Rgba(0.0, 0.0, 0.0, 1.0))
    g.set_illustration_properties(look)
    return g


def plate_balls(X_WO, spheres, name: str = "ball"):
    """The balls of a plate's ``spheres`` ((centre in O (3,), radius), ...) as geometry
    instances in the world (the plate's frame O at X_WO)."""
    X_WO = RigidTransform(X_WO)
    return [ball_geometry(X_WO @ RigidTransform(np.asarray(c, dtype=float)), r, f"{name}_{k}")
            for k, (c, r) in enumerate(spheres)]


# --- a rendered scene of one anchored quad ------------------------------------------------------

#: the render engine of the free-flying views (RenderEngineVtk, its default light)
RENDERER = "vtk"


def AddAnchoredScene(builder, geometry, source: str):
    """A SceneGraph (added to ``builder`` as ``scene_graph``) with a VTK render engine
    (:data:`RENDERER`) and ``geometry`` (a GeometryInstance, or a list of them) anchored
    under ``source``."""
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    source_id = scene_graph.RegisterSource(source)
    for g in geometry if isinstance(geometry, (list, tuple)) else [geometry]:
        scene_graph.RegisterAnchoredGeometry(source_id, g)
    return scene_graph


# --- the textured panel ------------------------------------------------------------------------

def panel_geometry(files: PanelFiles, X_PO, name: str = "panel"):
    """A ``GeometryInstance`` of the panel at X_PO, with illustration and perception roles
    (:func:`textured_quad`)."""
    return textured_quad(files.obj, X_PO, name)


__all__ = ["AddedTag", "textured_quad", "tag_geometry_instance", "add_tag", "add_moving_tag", "add_plate", "panel_geometry", "RENDERER", "AddAnchoredScene", "ball_geometry",
           "plate_balls"]
