"""Combines feature-valid flags: the AND of several 1.0 / 0.0 inputs."""

from pydrake.systems.framework import LeafSystem


class AllValid(LeafSystem):
    """Outputs 1.0 when every input is above 0.5, else 0.0.

    .. pydrake_system::

        name: AllValid
        input_ports:
        - valid_0
        - ...
        - valid_n-1
        output_ports:
        - valid
    """

    def __init__(self, *, num_inputs: int):
        super().__init__()
        self._inputs = [
            self.DeclareVectorInputPort(f"valid_{i}", 1)
            for i in range(num_inputs)
        ]
        # Only the inputs: without this the flag (and everything fed from
        # it) would be recomputed at every step of the diagram.
        self.DeclareVectorOutputPort(
            "valid",
            1,
            self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _calc(self, context, output):
        ok = all(port.Eval(context)[0] > 0.5 for port in self._inputs)
        output.SetFromVector([1.0 if ok else 0.0])
