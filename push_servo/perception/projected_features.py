"""``ProjectedFeatures``: the feature systems' outputs without a camera.

A stand-in, on the bench side, for one camera and the OpenCV detection
behind it (``perception.mode: projected``): the true geometry (SceneGraph
poses) projected through the true camera (the head mount's pose, the
intrinsics of the zoom of the moment), with Gaussian pixel noise, sampled
like ``BoxFeatures`` and ``ToolFeatures`` and under their validity rules
(:mod:`push_servo.perception.projection`). A feature point is hidden when
the segment from it to the camera centre passes through any rendered
geometry but the one it lies on (:mod:`push_servo.perception.occlusion`).
It is a sensor model, not controller knowledge: the controller still sees
only pixels.
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Mapping

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import QueryObject, Role, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import CameraConfig

from push_servo.perception.box_detection import (
    BoxDetectionParams,
    quad_centroid,
)
from push_servo.perception.fiducials import NUM_FIDUCIALS, order_fiducials
from push_servo.perception.occlusion import SceneOccluders
from push_servo.perception.projection import (
    RENDER_OFFSET_PX,
    box_top_reason,
    disc_samples,
    face_samples,
    fiducials_reason,
    frame_noise,
    held,
    lift,
    marker_reason,
    project_points,
    sphere_view_samples,
    zoomed_K,
)
from push_servo.perception.tool_detection import MarkerDetectionParams
from push_servo.scene.stereo_head import intrinsic_matrix
from push_servo.scene.zoom_camera import zoom_scale

# Samples per feature (see projection.py): along each box edge, the grid
# on the face and on the patch, the marker outline.
N_EDGE = 10
FACE_GRID = (6, 5)
PATCH_GRID = (3, 3)
N_RIM = 24
N_RINGS = 3
# A marker's points: its centre, its outline, its visible cap.
N_MARKER = 1 + N_RIM + N_RINGS * (N_RIM // 2)


@dc.dataclass
class ProjectedFrame:
    """One frame of :meth:`ProjectedFeatures.project`, before noise and
    hold: pixels (NaN where not defined) and the detectors' reasons ("" when
    valid)."""

    corners: np.ndarray | None = None
    box_reason: str = "no box"
    markers: dict = dc.field(default_factory=dict)  # name -> (uv, reason)
    fiducials: np.ndarray | None = None
    fiducials_reason: str = "no fiducials"


def _geometry(inspector, frame_id, suffix: str):
    for geometry_id in inspector.GetGeometries(frame_id, Role.kPerception):
        if inspector.GetName(geometry_id).endswith(suffix):
            return geometry_id
    raise ValueError(f"projected features: no rendered geometry {suffix!r}")


class ProjectedFeatures(LeafSystem):
    """One camera's features, projected from the true geometry.

    .. pydrake_system::

        name: ProjectedFeatures
        input_ports:
        - query_object
        - X_WH
        output_ports:
        - corners
        - centroid
        - valid
        - iiwa_left_marker
        - iiwa_left_marker_valid
        - iiwa_right_marker
        - iiwa_right_marker_valid
        - fiducials
        - fiducials_valid

    ``query_object`` is SceneGraph's, ``X_WH`` the true head pose (the
    ``StereoHeadMount``'s); the camera is ``X_HC`` in the head frame. The
    outputs are those of ``BoxFeatures`` (``corners`` (8, object-fixed
    order), ``centroid`` (2, the diagonals' intersection), ``valid``; only
    with a ``box``) and ``ToolFeatures`` (``{name}_marker`` (2) and
    ``{name}_marker_valid`` per ``tools`` entry), and with ``fiducials``
    the four fiducial centres (8, ordered as ``detect_fiducials`` orders
    them) and ``fiducials_valid``.

    Timing and hold as the feature systems: one periodic update
    (``period``, ``offset``) stores the frame in discrete state; a feature
    not seen sets its ``valid`` to 0 and keeps its last valid pixels
    (zeros before the first). Pixels include the renderer's half-pixel
    offset (``render_offset_px``) and Gaussian noise of std
    ``pixel_noise_px`` (``projection.frame_noise``, seeded by ``seed``,
    ``stream`` and the frame's index).
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        camera: CameraConfig,
        X_HC: RigidTransform,
        tools: Mapping[str, object],
        box=None,
        fiducials=None,
        zooms=(),
        period: float,
        offset: float = 0.0,
        pixel_noise_px: float = 0.0,
        seed: int = 0,
        stream: int = 0,
        render_offset_px=RENDER_OFFSET_PX,
    ):
        super().__init__()
        inspector = scene_graph.model_inspector()
        self._occluders = SceneOccluders(inspector=inspector)
        self._K = intrinsic_matrix(camera=camera)
        self._size = (camera.width, camera.height)
        self._near = camera.clipping_near
        self._X_HC = RigidTransform(X_HC)
        self._zooms = list(zooms)
        self._period, self._offset = period, offset
        self._noise = (float(pixel_noise_px), int(seed), int(stream))
        self._render_offset = np.asarray(render_offset_px, float)
        self._box_params = BoxDetectionParams()
        self._marker_params = MarkerDetectionParams()
        self._groups = []  # (name of the rows, exclude mask rows)
        self._setup_box(plant, inspector, box)
        self._setup_tools(plant, inspector, tools)
        self._setup_fiducials(plant, inspector, fiducials)
        self._exclude = np.vstack([rows for _, rows in self._groups])

        self._query = self.DeclareAbstractInputPort(
            "query_object", Value(QueryObject())
        )
        self._head = self.DeclareAbstractInputPort(
            "X_WH", Value(RigidTransform())
        )
        self._state = {}
        outputs = []
        if self._box is not None:
            outputs += [("corners", 8), ("centroid", 2), ("valid", 1)]
        for name in self._tools:
            outputs += [(f"{name}_marker", 2), (f"{name}_marker_valid", 1)]
        if self._fiducials is not None:
            n = 2 * NUM_FIDUCIALS
            outputs += [("fiducials", n), ("fiducials_valid", 1)]
        for name, size in outputs:
            self._state[name] = self.DeclareDiscreteState(size)
            self.DeclareStateOutputPort(name, self._state[name])
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )

    # --- construction: the geometries of the features ----------------------

    def _mask(self, n: int, geometry_ids) -> np.ndarray:
        rows = np.zeros((n, len(self._occluders.geometry_ids)), bool)
        for geometry_id in geometry_ids:
            rows[:, self._occluders.index(geometry_id)] = True
        return rows

    def _setup_box(self, plant, inspector, box) -> None:
        self._box = None
        if box is None:
            return
        body = plant.GetBodyByName("box", box)
        frame_id = plant.GetBodyFrameIdOrThrow(body.index())
        slab = _geometry(inspector, frame_id, "top_slab_visual")
        patch = _geometry(inspector, frame_id, "corner_0_patch_visual")
        s, q = inspector.GetShape(slab), inspector.GetShape(patch)
        corners, edges, cells = face_samples(
            size=(s.width(), s.depth()),
            n_edge=N_EDGE,
            grid=FACE_GRID,
            trim=self._box_params.edge_trim,
        )
        p_corners, _, p_cells = face_samples(
            size=(q.width(), q.depth()), n_edge=1, grid=PATCH_GRID, trim=0.0
        )
        # The slab's top in its frame (the box's top face), then the patch's.
        self._box = dict(
            slab=slab,
            patch=patch,
            slab_points=lift(
                xy=np.vstack([corners, edges.reshape(-1, 2), cells]),
                z=0.5 * s.height(),
            ),
            patch_points=lift(
                xy=np.vstack([p_corners, p_cells]), z=0.5 * q.height()
            ),
        )
        n = len(self._box["slab_points"]) + len(self._box["patch_points"])
        own = inspector.GetGeometries(frame_id, Role.kPerception)
        self._groups.append(("box", self._mask(n, own)))

    def _setup_tools(self, plant, inspector, tools) -> None:
        self._tools = {}
        for name, instance in tools.items():
            body = plant.GetBodyByName("tool_body", instance)
            frame_id = plant.GetBodyFrameIdOrThrow(body.index())
            marker = _geometry(inspector, frame_id, "marker_visual")
            self._tools[name] = dict(
                geometry=marker, radius=inspector.GetShape(marker).radius()
            )
            self._groups.append((name, self._mask(N_MARKER, [marker])))

    def _setup_fiducials(self, plant, inspector, fiducials) -> None:
        self._fiducials = None
        if fiducials is None:
            return
        body = plant.GetBodyByName("fiducials", fiducials)
        frame_id = plant.GetBodyFrameIdOrThrow(body.index())
        discs = sorted(
            inspector.GetGeometries(frame_id, Role.kPerception),
            key=inspector.GetName,
        )
        if len(discs) != NUM_FIDUCIALS:
            raise ValueError(f"projected features: {len(discs)} fiducials")
        self._fiducials = []
        for disc in discs:
            shape = inspector.GetShape(disc)
            points = disc_samples(radius=shape.radius())
            points[:, 2] = 0.5 * shape.length()
            self._fiducials.append((disc, points))
            self._groups.append(("fiducial", self._mask(len(points), [disc])))

    # --- one frame ---------------------------------------------------------

    def camera(self, *, X_WH: RigidTransform, t: float):
        """(K, X_WC) of the true camera at time ``t``."""
        K = zoomed_K(K=self._K, scale=zoom_scale(zooms=self._zooms, t=t))
        return K, X_WH @ self._X_HC

    def project(
        self, *, query: QueryObject, X_WH: RigidTransform, t: float
    ) -> ProjectedFrame:
        """The noise-free features of the frame at ``t`` (the plain
        computation behind the update)."""
        K, X_WC = self.camera(X_WH=X_WH, t=t)
        o = X_WC.translation()
        points, layout = [], {}

        def add(key, p_W):
            start = sum(len(x) for x in points)
            layout[key] = slice(start, start + len(p_W))
            points.append(p_W)

        box = self._box
        if box is not None:
            X_WS = query.GetPoseInWorld(box["slab"])
            X_WP = query.GetPoseInWorld(box["patch"])
            add("slab", (X_WS @ box["slab_points"].T).T)
            add("patch", (X_WP @ box["patch_points"].T).T)
        for name, tool in self._tools.items():
            centre = query.GetPoseInWorld(tool["geometry"]).translation()
            rim, interior, _ = sphere_view_samples(
                centre_W=centre,
                radius=tool["radius"],
                camera_W=o,
                n_rim=N_RIM,
                n_rings=N_RINGS,
            )
            add(name, np.vstack([centre, rim, interior]))
        for i, (disc, p_G) in enumerate(self._fiducials or []):
            add(f"fiducial_{i}", (query.GetPoseInWorld(disc) @ p_G.T).T)
        p_W = np.vstack(points)
        uv, depth = project_points(K=K, X_WC=X_WC, p_W=p_W)
        uv = uv + self._render_offset
        visible = ~self._occluders.hidden(
            query=query, points_W=p_W, camera_W=o, exclude=self._exclude
        )
        frame = ProjectedFrame()
        if box is not None:
            frame.corners, frame.box_reason = self._box_frame(
                uv, depth, visible, layout, X_WS, o
            )
        for name in self._tools:
            rows = layout[name]
            u, d, v = uv[rows], depth[rows], visible[rows]
            frame.markers[name] = (
                u[0],
                marker_reason(
                    centre_uv=u[0],
                    centre_depth=d[0],
                    rim_uv=u[1 : 1 + N_RIM],
                    rim_visible=v[1 : 1 + N_RIM],
                    interior_visible=v[1 + N_RIM :],
                    image_size=self._size,
                    near=self._near,
                    params=self._marker_params,
                ),
            )
        if self._fiducials is not None:
            rows = [layout[f"fiducial_{i}"] for i in range(NUM_FIDUCIALS)]
            frame.fiducials_reason = fiducials_reason(
                uv=np.array([uv[r] for r in rows]),
                depth=np.array([depth[r] for r in rows]),
                visible=np.array([visible[r] for r in rows]),
                image_size=self._size,
                near=self._near,
            )
            frame.fiducials = order_fiducials(
                points=np.array([uv[r][0] for r in rows])
            )
        return frame

    def _box_frame(self, uv, depth, visible, layout, X_WS, o):
        slab, patch = layout["slab"], layout["patch"]
        u, d, v = uv[slab], depth[slab], visible[slab]
        n_edges = 4 * N_EDGE
        corners = u[:4]
        normal = X_WS.rotation().col(2)
        facing = bool(normal @ (o - X_WS.translation()) > 0)
        reason = box_top_reason(
            corners_uv=corners,
            corners_depth=d[:4],
            corners_visible=v[:4],
            facing=facing,
            edges_visible=v[4 : 4 + n_edges].reshape(4, N_EDGE),
            face_visible=float(np.mean(v[4 + n_edges :])),
            patch_uv=uv[patch][:4],
            patch_visible=float(np.mean(visible[patch][4:])),
            image_size=self._size,
            near=self._near,
            params=self._box_params,
        )
        return corners, reason

    # --- the update: noise and hold ----------------------------------------

    def _update(self, context, discrete_state) -> EventStatus:
        t = context.get_time()
        frame = self.project(
            query=self._query.Eval(context), X_WH=self._head.Eval(context), t=t
        )
        std, seed, stream = self._noise
        k = int(round((t - self._offset) / self._period))
        noise = frame_noise(
            seed=seed,
            stream=stream,
            frame=k,
            std=std,
            size=8 + 2 * len(self._tools) + 2 * NUM_FIDUCIALS,
        )

        def store(name, value, valid):
            """The pixels ``name`` (held when not ``valid``), its flag."""
            state = discrete_state.get_mutable_vector(self._state[name])
            value = held(last=state.value(), new=value, valid=valid)
            state.SetFromVector(value)
            flag = "valid" if name == "corners" else f"{name}_valid"
            discrete_state.get_mutable_vector(self._state[flag]).SetAtIndex(
                0, 1.0 if valid else 0.0
            )

        if self._box is not None:
            ok = frame.box_reason == ""
            corners = frame.corners + noise[:8].reshape(4, 2)
            store("corners", corners.ravel(), ok)
            if ok:
                centroid = discrete_state.get_mutable_vector(
                    self._state["centroid"]
                )
                centroid.SetFromVector(quad_centroid(corners=corners))
        for i, (name, (uv, reason)) in enumerate(frame.markers.items()):
            e = noise[8 + 2 * i : 10 + 2 * i]
            store(f"{name}_marker", uv + e, reason == "")
        if self._fiducials is not None:
            ok = frame.fiducials_reason == ""
            store("fiducials", frame.fiducials.ravel() + noise[-8:], ok)
        return EventStatus.Succeeded()


def AddProjectedFeatures(
    *,
    builder,
    scene,
    scenario,
    side: str,
    period: float,
    offset: float,
    pixel_noise_px: float | None = None,
    render_offset_px=RENDER_OFFSET_PX,
) -> ProjectedFeatures:
    """Adds the ``{side}_projected_features`` of a scene
    (``scene.builder.Scene``) and a scenario: its camera ``side`` (left,
    right) of the stereo head, its box, tools and fiducials, noise
    ``pixel_noise_px`` (the scenario's ``perception.pixel_noise_px`` if
    None) seeded by ``scenario.seed``, the renderer's offset
    ``render_offset_px``; connects the query object and the head pose."""
    from push_servo.scene.stereo_head import camera_configs, head_camera_poses

    head = scenario.stereo_head
    sides = ("left", "right")
    camera = camera_configs(config=head)[sides.index(side)]
    plant = scene.plant
    noise = (
        scenario.perception.pixel_noise_px
        if pixel_noise_px is None
        else pixel_noise_px
    )
    fiducials = (
        plant.GetModelInstanceByName("fiducials")
        if plant.HasModelInstanceNamed("fiducials")
        else None
    )
    system = builder.AddSystem(
        ProjectedFeatures(
            plant=plant,
            scene_graph=scene.scene_graph,
            camera=camera,
            X_HC=head_camera_poses(baseline=head.baseline)[side],
            tools={arm.config.name: arm.tool for arm in scene.arms},
            box=scene.box,
            fiducials=fiducials,
            zooms=head.zooms,
            period=period,
            offset=offset,
            pixel_noise_px=noise,
            seed=scenario.seed,
            stream=sides.index(side),
            render_offset_px=render_offset_px,
        )
    )
    system.set_name(f"{side}_projected_features")
    builder.Connect(
        scene.scene_graph.get_query_output_port(),
        system.GetInputPort("query_object"),
    )
    builder.Connect(
        scene.head_mount.GetOutputPort("X_WH"), system.GetInputPort("X_WH")
    )
    return system
