"""``ContactMonitor``: which bodies touched, for scoring only.

It reads the plant's contact results (ground truth) and is wired outside
the controller. Each contact is put in a class by the model instances of
its two bodies:

- ``tool_box``: a pusher tool on the box (expected);
- ``arm_box``: an iiwa link on the box;
- ``arm_arm``: the two arms (links or tools) on each other;
- ``arm_table``: an arm (link or tool) on the table;
- ``box_table`` and anything else are not recorded.

The state holds, per class, the largest contact force seen (N), the
number of samples in contact, and the time and the two bodies (indices) of
the first contact (NaN until one is seen): where a campaign's collision
happened, in which phase and between which links.
"""

import numpy as np
from pydrake.multibody.plant import ContactResults
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import EventStatus, LeafSystem

CLASSES = ("tool_box", "arm_box", "arm_arm", "arm_table")
FIELDS = (
    "max_force_N",
    "samples",
    "first_time_s",
    "first_body_a",
    "first_body_b",
)
"""The values recorded per class, in the output's order."""


class ContactMonitor(LeafSystem):
    """Records unexpected contacts (see the module docstring).

    .. pydrake_system::

        name: ContactMonitor
        input_ports:
        - contact_results
        output_ports:
        - contacts

    ``contacts``: the ``FIELDS`` for each class of ``CLASSES``, in that
    order.
    """

    def __init__(self, *, scene, period: float = 0.01):
        super().__init__()
        self.set_name("contact_monitor")
        plant = scene.plant
        self._plant = plant
        self._inspector = scene.scene_graph.model_inspector()
        self._owner = {}
        for i, arm in enumerate(scene.arms):
            self._owner[arm.iiwa] = ("arm", i)
            self._owner[arm.tool] = ("tool", i)
        self._box = scene.box
        self._table = plant.GetModelInstanceByName("table")
        self._input = self.DeclareAbstractInputPort(
            "contact_results",
            plant.get_contact_results_output_port().Allocate(),
        )
        initial = np.zeros((len(CLASSES), len(FIELDS)))
        initial[:, 2:] = np.nan
        self._state = self.DeclareDiscreteState(initial.ravel())
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=0.0, update=self._update
        )
        self.DeclareStateOutputPort("contacts", self._state)

    def _kind(self, instance):
        if instance == self._box:
            return ("box", -1)
        if instance == self._table:
            return ("table", -1)
        return self._owner.get(instance, ("other", -1))

    def classify(self, a, b) -> str | None:
        """The class of a contact between model instances ``a`` and ``b``."""
        (ka, ia), (kb, ib) = self._kind(a), self._kind(b)
        kinds = {ka, kb}
        arms = {"arm", "tool"}
        if kinds == {"tool", "box"}:
            return "tool_box"
        if kinds == {"arm", "box"}:
            return "arm_box"
        if ka in arms and kb in arms and ia != ib:
            return "arm_arm"
        if kinds & arms and "table" in kinds:
            return "arm_table"
        return None

    def _body(self, geometry_id):
        frame = self._inspector.GetFrameId(geometry_id)
        return self._plant.GetBodyFromFrameId(frame)

    def _contacts(self, results: ContactResults):
        plant = self._plant
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            yield (
                plant.get_body(info.bodyA_index()),
                plant.get_body(info.bodyB_index()),
                float(np.linalg.norm(info.contact_force())),
            )
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            yield (
                self._body(surface.id_M()),
                self._body(surface.id_N()),
                float(np.linalg.norm(info.F_Ac_W().translational())),
            )

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state).get_value()
        values = np.array(state).reshape(len(CLASSES), len(FIELDS))
        seen = set()
        for a, b, force in self._contacts(self._input.Eval(context)):
            kind = self.classify(a.model_instance(), b.model_instance())
            if kind is None:
                continue
            k = CLASSES.index(kind)
            values[k, 0] = max(values[k, 0], force)
            if np.isnan(values[k, 2]):
                values[k, 2:] = [context.get_time(), a.index(), b.index()]
            seen.add(k)
        for k in seen:
            values[k, 1] += 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            values.ravel()
        )
        return EventStatus.Succeeded()


def contact_summary(values, *, plant=None) -> dict:
    """The monitor's output as ``{class: {max_force_N, samples,
    first_time_s, first_bodies}}``; ``first_bodies`` names the first
    contact's two bodies (with ``plant``; their indices without), or is
    None before any contact."""
    values = np.asarray(values, float).reshape(len(CLASSES), len(FIELDS))
    summary = {}
    for kind, (force, samples, first, a, b) in zip(
        CLASSES, values, strict=True
    ):
        bodies = None
        if not np.isnan(first):
            bodies = [int(a), int(b)]
            if plant is not None:
                bodies = [_body_name(plant, i) for i in bodies]
        summary[kind] = {
            "max_force_N": float(force),
            "samples": int(samples),
            "first_time_s": None if np.isnan(first) else float(first),
            "first_bodies": bodies,
        }
    return summary


def _body_name(plant, index: int) -> str:
    body = plant.get_body(BodyIndex(index))
    instance = plant.GetModelInstanceName(body.model_instance())
    return f"{instance}::{body.name()}"
