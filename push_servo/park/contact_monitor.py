"""``ContactMonitor``: which bodies touched, for scoring only.

It reads the plant's contact results (ground truth) and is wired outside
the controller. Each contact is put in a class by the model instances of
its two bodies:

- ``tool_box``: a pusher tool on the box (expected);
- ``arm_box``: an iiwa link on the box;
- ``arm_arm``: the two arms (links or tools) on each other;
- ``arm_table``: an arm (link or tool) on the table;
- ``box_table`` and anything else are not recorded.

The state holds, per class, the largest contact force seen (N) and the
number of samples in contact.
"""

import numpy as np
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import EventStatus, LeafSystem

CLASSES = ("tool_box", "arm_box", "arm_arm", "arm_table")


class ContactMonitor(LeafSystem):
    """Records unexpected contacts (see the module docstring).

    .. pydrake_system::

        name: ContactMonitor
        input_ports:
        - contact_results
        output_ports:
        - contacts

    ``contacts``: ``[max force (N), samples in contact]`` for each class of
    ``CLASSES``, in that order.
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
        self._state = self.DeclareDiscreteState(2 * len(CLASSES))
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

    def _body_instance(self, geometry_id):
        frame = self._inspector.GetFrameId(geometry_id)
        return self._plant.GetBodyFromFrameId(frame).model_instance()

    def _contacts(self, results: ContactResults):
        plant = self._plant
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            yield (
                plant.get_body(info.bodyA_index()).model_instance(),
                plant.get_body(info.bodyB_index()).model_instance(),
                float(np.linalg.norm(info.contact_force())),
            )
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            yield (
                self._body_instance(surface.id_M()),
                self._body_instance(surface.id_N()),
                float(np.linalg.norm(info.F_Ac_W().translational())),
            )

    def _update(self, context, discrete_state):
        values = np.array(context.get_discrete_state(self._state).get_value())
        seen = set()
        for a, b, force in self._contacts(self._input.Eval(context)):
            kind = self.classify(a, b)
            if kind is None:
                continue
            k = CLASSES.index(kind)
            values[2 * k] = max(values[2 * k], force)
            seen.add(k)
        for k in seen:
            values[2 * k + 1] += 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(values)
        return EventStatus.Succeeded()


def contact_summary(values) -> dict:
    """The monitor's output as ``{class: {max_force_N, samples}}``."""
    values = np.asarray(values, float)
    return {
        kind: {
            "max_force_N": float(values[2 * k]),
            "samples": int(values[2 * k + 1]),
        }
        for k, kind in enumerate(CLASSES)
    }
