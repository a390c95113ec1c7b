"""Your own servo law in a scenario's diagram: a factory ``module:function`` that returns a
Drake system with the servo's ports (the contract below), run like the built-in law.

The contract (the same as :class:`drake_vs.systems.ServoController`'s; n points, k
diagnostics):

=============== ====== ==================================================================
input port      size   meaning
=============== ====== ==================================================================
``features``    2n     normalised image coordinates (x1, y1, ...), NaN when unseen
``depths``      n      depth Z of each point in the camera frame (m), as the scenario's
                       ``servo.depth`` gives it (measured, constant or estimated)
``visible``     n      1.0 when the point is seen, else 0.0
``X_CO``        —      abstract RigidTransform cMo; only when the scheme needs a pose
``pose_valid``  1      1.0 when X_CO is usable; only with ``X_CO``
``error_rate``  2n     feed-forward de/dt (task units / s); only with ``servo.feedforward``
=============== ====== ==================================================================

and ``task_features`` (m, the task's size): the measured features of a
``!Features {measure: image}`` task (robot), NaN when not measured.

=============== ====== ==================================================================
output port     size   meaning
=============== ====== ==================================================================
``twist``       6      camera twist (vx, vy, vz, wx, wy, wz) in the camera frame, m/s and
                       rad/s, held between samples
``valid``       1      1.0 when the law could act (the robot's safety layer decays the
                       command without it)
``diagnostics`` k      the record logged each step, named by ``diagnostic_names()``
=============== ====== ==================================================================

``diagnostic_names()`` (a method of the system) lists the k names; it must hold
``error_norm`` (what the stop rule reads, task units).  The log takes ``e0 …``,
``depth_used0 …``, ``condition_number``, ``gain``, ``saturation_scale``, ``valid``,
``scheme`` and ``rank`` from it when present (missing ones are empty cells).  Rates: the system is
evaluated at the servo samples t_k = offset + k·period (given in the request); a
discrete update / publish period of its own should use the same.
"""
from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import os
from typing import Callable

from drake_vs.app import builders
from drake_vs.app.errors import ScenarioError
from drake_vs.app.scenario import Scenario, factory_spec
from drake_vs.core.camera import CameraIntrinsics
from drake_vs.diagrams.eye_in_hand import servo_offset


@dataclasses.dataclass(frozen=True)
class ControllerRequest:
    """What a controller factory is called with: the scenario, its
    :class:`~drake_vs.diagrams.servo.ServoConfig` (``tasks``: the scheme's task(s), to wrap
    or ignore; ``desired_xy`` (n, 2) normalised; ``error_size``), the servo ``period``
    and first sample time ``offset`` (s), and the ``camera`` intrinsics the law believes in
    (``servo.camera_model`` when set, else the true camera)."""
    scenario: Scenario
    spec: object
    period: float
    offset: float
    camera: CameraIntrinsics

    @property
    def num_points(self) -> int:
        return int(self.spec.desired_xy.shape[0])


def absolute_spec(text: str) -> str:
    """``text`` with a ``FILE.py`` made absolute (a run folder's scenario.yaml then names the
    same file from anywhere)."""
    module_name, function = factory_spec(text, "--controller")
    if module_name.endswith(".py"):
        module_name = os.path.abspath(module_name)
    return f"{module_name}:{function}"


def load_factory(text: str, key: str = "--controller") -> Callable:
    """The function named by ``module:function`` (an importable module) or
    ``path/to/file.py:function``; raises :class:`ScenarioError` naming what is wrong
    (``key``: the option or scenario key that gave it)."""
    module_name, function = factory_spec(text, key)
    try:
        if module_name.endswith(".py"):
            if not os.path.isfile(module_name):
                raise ScenarioError(f"{key}: no such file {module_name!r}")
            spec = importlib.util.spec_from_file_location("drake_vs_custom_controller", module_name)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ScenarioError:
        raise
    except Exception as ex:  # noqa: BLE001 - the user's module: report, do not crash
        raise ScenarioError(f"{key}: cannot import {module_name!r}: {type(ex).__name__}: {ex}") from None
    factory = getattr(module, function, None)
    if not callable(factory):
        raise ScenarioError(f"{key}: {module_name!r} has no function {function!r}")
    return factory


def request_for(sc: Scenario) -> ControllerRequest:
    """The :class:`ControllerRequest` of scenario ``sc``."""
    offset = 0.0
    if sc.is_robot:
        offset = servo_offset(sc.platform.sensor)
    spec = builders.make_servo_config(sc)
    if sc.is_robot:         # a measured feature task's s* taught on the goal view, as the built-in law's
        builders.teach_desired_features(sc, builders.make_eye_in_hand_setup(sc), spec)
    return ControllerRequest(sc, spec, sc.servo_period, offset, builders.make_law_camera(sc))


def make_controller(factory: Callable, sc: Scenario):
    """Call ``factory(request)`` and check the system it returns against the contract."""
    request = request_for(sc)
    try:
        system = factory(request)
    except Exception as ex:  # noqa: BLE001 - the user's code: report, do not crash
        raise ScenarioError(f"--controller: the factory raised {type(ex).__name__}: {ex}") from None
    check_ports(system, request)
    return system


def check_ports(system, request: ControllerRequest) -> None:
    """Raise :class:`ScenarioError` naming the first port (or method) the contract misses."""
    n, spec = request.num_points, request.spec
    need_in = {"features": 2 * n, "depths": n, "visible": n}
    if spec.needs_pose:
        need_in.update(X_CO=None, pose_valid=1)
    if spec.feedforward is not None:
        need_in["error_rate"] = 2 * n
    if any("s" in getattr(task, "inputs", ()) for task in spec.tasks):
        need_in["task_features"] = spec.error_size
    need_out = {"twist": 6, "valid": 1, "diagnostics": None}
    for kind, has, get, need in (("input", "HasInputPort", "GetInputPort", need_in),
                                 ("output", "HasOutputPort", "GetOutputPort", need_out)):
        if not hasattr(system, has):
            raise ScenarioError(f"--controller: the factory returned {type(system).__name__}, "
                                "not a Drake system")
        for name, size in need.items():
            if not getattr(system, has)(name):
                raise ScenarioError(f"--controller: the system has no {kind} port {name!r}"
                                    + ("" if size is None else f" (size {size})"))
            port = getattr(system, get)(name)
            if size is not None and port.size() != size:
                raise ScenarioError(f"--controller: {kind} port {name!r} has size {port.size()}, "
                                    f"needs {size}")
    names = getattr(system, "diagnostic_names", None)
    if not callable(names):
        raise ScenarioError("--controller: the system needs a diagnostic_names() method")
    names = list(names())
    k = system.GetOutputPort("diagnostics").size()
    if len(names) != k or "error_norm" not in names:
        raise ScenarioError(f"--controller: diagnostic_names() must name the {k} diagnostics "
                            f"and include 'error_norm', got {names}")


__all__ = ["ControllerRequest", "absolute_spec", "load_factory", "request_for", "make_controller", "check_ports"]
