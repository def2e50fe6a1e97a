"""How near the two arms are to each other, as the controller can tell.

Two arms pushing one box work side by side, and their links meet. The
tool lean (``control.tool_lean``) keeps the wrists apart while the
markers are near each other, but the links can meet with the markers
farther apart: in the wide campaign (session 29, seeds 1000-1019) three of
twenty episodes ended arm on arm at 0.2-2 kN, in a couple's turn (left
link 5 on right link 3, left link 4 on right link 6: one arm stretched far
out, the other's wrist beside its forearm, the markers 0.35 m apart and
the lean at half) and in a retreat (link 5 on link 5). So the lean is
also taken in full while the arms themselves are near (``ArmClearance``
into ``ToolLean``'s ``clearance`` input), and a turn or a push that
brings them nearer still than ``STOP`` is ended there (the supervisor's
``arms_clearance`` input): the arms retreat and the next move is planned
from the image.

The distance is what each arm's controller has of its own: the two arms'
joint states, their kinematics and collision shapes (``models/iiwa14``,
the tools) and the cell's layout (each ``ArmConfig.base_xy_yaw``), never
a camera's calibration. It is Drake's signed distance
(``QueryObject.ComputeSignedDistancePairwiseClosestPoints``) on a plant
of the two arms of its own, pairs within one arm filtered out.

Tried and not kept (session 30, measured on the wide seeds 1000-1019 and
kinematically): a clearance task in each arm's redundancy. Below the
tool axis, in the posture's place, the null space left by the tool point
and axis (two of seven joints) barely moves the closest pair (a wrist or
a forearm by a stretched elbow): it changed no outcome of the three
arm-on-arm seeds. Above the tool axis it tilted the tools without bound,
and where two pairs are nearly as close the closest one alternates,
which switches the null space: three episodes ended with the arms thrown
at 10-41 kN.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from push_servo.scene.builder import AddArm, X_WBase
from push_servo.scene.scenario import ArmConfig

ACTIVE = 0.08
"""Arms nearer than this (m) begin to lean their tools: the tool lean's
own figure (vertical tools 0.20 m apart on one face leave the forearms
-0.4 to -1.7 cm apart, leaned +9.4 to +11 cm, ``nominal_arm.
TOOL_LEAN_DEG``), so a leaned pair stays outside it."""
FULL = 0.05
"""Arms nearer than this (m): the full lean; linear between FULL and
ACTIVE."""
STOP = 0.02
"""Arms nearer than this (m) end a move in contact (a turn or a push; the
supervisor's ``arms_clearance`` input): the lean is full from FULL, and
what still closes in from there is the move itself (wide seed 1002's
couple, fully leaned, closed 4.7 cm in 1 s of its turn and met arm on
arm at 5.5 kN)."""
PERIOD = 0.04
"""The update period (s; the park controller gives it the cameras'): the
supervisor reads the clearance at that rate, and at the arms' speeds in a
turn (a few cm/s between them) it moves by 1-2 mm in it. At 100 Hz the
query cost 1.8 % of the rendered loop's wall time (``benchmarks/
bench_park.py``, 0.27 s of 14.8 s for 8 s simulated)."""
FAR = 1.0
"""Clearances beyond this (m) are not looked for (reported as FAR)."""


def clearance_weight(*, clearance: float) -> float:
    """The share of the full lean at the arms' ``clearance`` (m): 0 from
    ACTIVE up, 1 from FULL down, linear in between."""
    return float(np.clip((ACTIVE - clearance) / (ACTIVE - FULL), 0.0, 1.0))


class CellArms:
    """The two arms of the cell with their tools and collision shapes, on
    their bases (the cell's layout), for the distance between them (a
    plant of its own; the simulated one is never read)."""

    def __init__(self, *, arms: Sequence[ArmConfig]):
        if len(arms) != 2:
            raise ValueError("CellArms needs exactly two arms")
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self._arms = [
            AddArm(
                plant=plant, config=arm, X_WB=X_WBase(xy_yaw=arm.base_xy_yaw)
            )
            for arm in arms
        ]
        plant.Finalize()
        # Each arm's joint velocities in the cell plant's v, in its order.
        self._v_columns = [
            [
                plant.get_joint(j).velocity_start()
                for j in plant.GetJointIndices(arm.iiwa)
                if plant.get_joint(j).num_velocities() == 1
            ]
            for arm in self._arms
        ]
        self._diagram = builder.Build()
        self._plant, self._scene_graph = plant, scene_graph
        context = self._diagram.CreateDefaultContext()
        self._context = context
        self._plant_context = plant.GetMyContextFromRoot(context)
        self._sg_context = scene_graph.GetMyContextFromRoot(context)
        manager = scene_graph.collision_filter_manager(self._sg_context)
        for arm in self._arms:
            ids = []
            for instance in (arm.iiwa, arm.tool):
                for body in plant.GetBodyIndices(instance):
                    ids += plant.GetCollisionGeometriesForBody(
                        plant.get_body(body)
                    )
            manager.Apply(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids))
            )

    @property
    def names(self) -> list[str]:
        return [arm.config.name for arm in self._arms]

    def clearance(self, *, q: Sequence[np.ndarray]) -> float:
        """The least signed distance (m) between the one arm's links and
        tool and the other's, at the joint positions ``q`` (one per arm, in
        the order of ``names``); FAR when none is nearer."""
        return self.clearance_and_closing(q=q, v=None)[0]

    def clearance_and_closing(
        self, *, q: Sequence[np.ndarray], v: Sequence[np.ndarray] | None
    ) -> tuple[float, np.ndarray]:
        """``clearance`` and each arm's share of the speed (m/s) at which
        it shrinks, at joint velocities ``v``: for the closest pair, the
        speed of the arm's witness point towards the other's along the
        pair's normal (positive: closing in), so that the clearance's
        rate is minus their sum. Zeros when no pair is within FAR or
        ``v`` is None."""
        for arm, q_arm in zip(self._arms, q, strict=True):
            self._plant.SetPositions(self._plant_context, arm.iiwa, q_arm)
        query = self._scene_graph.get_query_output_port().Eval(self._sg_context)
        pairs = query.ComputeSignedDistancePairwiseClosestPoints(
            max_distance=FAR
        )
        closing = np.zeros(2)
        if not pairs:
            return FAR, closing
        pair = min(pairs, key=lambda p: p.distance)
        if v is None:
            return pair.distance, closing
        # nhat_BA_W points from B's witness point to A's: A closes in
        # moving along -nhat, B along +nhat.
        for geometry, p_GC, sign in (
            (pair.id_A, pair.p_ACa, -1.0),
            (pair.id_B, pair.p_BCb, 1.0),
        ):
            k, speed = self._witness_speed(
                query=query, geometry=geometry, p_GC=p_GC, v=v
            )
            closing[k] = sign * float(pair.nhat_BA_W @ speed)
        return pair.distance, closing

    def _witness_speed(self, *, query, geometry, p_GC, v):
        """(arm index, world velocity) of the point ``p_GC`` of a collision
        geometry (its own frame) at joint velocities ``v``."""
        inspector = query.inspector()
        plant, context = self._plant, self._plant_context
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry))
        p_BC = inspector.GetPoseInFrame(geometry) @ np.asarray(p_GC)
        W = plant.world_frame()
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, body.body_frame(), p_BC, W, W
        )
        k = next(
            i
            for i, arm in enumerate(self._arms)
            if body.model_instance() in (arm.iiwa, arm.tool)
        )
        return k, J[:, self._v_columns[k]] @ np.asarray(v[k], float)


class ArmClearance(LeafSystem):
    """The clearance between the two arms from their joint states (module
    note).

    .. pydrake_system::

        name: ArmClearance
        input_ports:
        - <arm>_state
        output_ports:
        - clearance
        - closing

    ``<arm>_state`` (14): each arm's (q, v); ``clearance`` (1, m): the
    least signed distance between the arms (``CellArms.clearance``);
    ``closing`` (2, m/s): each arm's share of the speed at which it
    shrinks (``CellArms.clearance_and_closing``). Both held between
    updates (one periodic update, ``period`` and ``offset``).
    """

    def __init__(
        self,
        *,
        arms: Sequence[ArmConfig],
        period: float = PERIOD,
        offset: float = 0.0,
    ):
        super().__init__()
        self.set_name("arm_clearance")
        self._cell = CellArms(arms=arms)
        self._inputs = [
            self.DeclareVectorInputPort(f"{name}_state", 14)
            for name in self._cell.names
        ]
        self._index = self.DeclareDiscreteState([FAR])
        self._closing = self.DeclareDiscreteState(2)
        self.DeclareStateOutputPort("clearance", self._index)
        self.DeclareStateOutputPort("closing", self._closing)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=offset, update=self._update
        )
        self.DeclareInitializationDiscreteUpdateEvent(self._update)

    @property
    def cell(self) -> CellArms:
        return self._cell

    def _update(self, context, discrete_state):
        x = [port.Eval(context) for port in self._inputs]
        clearance, closing = self._cell.clearance_and_closing(
            q=[x_arm[:7] for x_arm in x], v=[x_arm[7:] for x_arm in x]
        )
        discrete_state.set_value(self._index, [clearance])
        discrete_state.set_value(self._closing, closing)
