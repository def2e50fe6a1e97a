"""Wall time spent in each Python system's callbacks, by system name.

    with CallbackTimer() as timer:
        diagram = build()          # systems declared inside are timed
        simulator.AdvanceTo(t)
    timer.by_system()              # {"supervisor": 1.2, ...} seconds

While active, the timer wraps every Python callback a ``LeafSystem``
declares (output-port calcs, periodic, per-step, forced and
initialization events) in a stopwatch keyed by the declaring system. A
callback that evaluates another system's port (which runs that system's
callback) is charged only its own, exclusive time. Systems written in C++
(the plant, SceneGraph, the cameras, zero-order holds, Drake's
controllers) declare no Python callbacks, so their time is what is left.

The wrapper costs about a microsecond per call; ``calls`` counts them so
the overhead can be stated.
"""

import functools
import time
from collections import defaultdict

from pydrake.systems.framework import LeafSystem

# Declare* methods whose callable arguments are callbacks.
_DECLARERS = (
    "DeclareAbstractOutputPort",
    "DeclareVectorOutputPort",
    "DeclarePeriodicDiscreteUpdateEvent",
    "DeclarePeriodicUnrestrictedUpdateEvent",
    "DeclarePeriodicPublishEvent",
    "DeclarePerStepDiscreteUpdateEvent",
    "DeclarePerStepUnrestrictedUpdateEvent",
    "DeclarePerStepPublishEvent",
    "DeclareForcedDiscreteUpdateEvent",
    "DeclareForcedUnrestrictedUpdateEvent",
    "DeclareForcedPublishEvent",
    "DeclareInitializationDiscreteUpdateEvent",
    "DeclareInitializationUnrestrictedUpdateEvent",
    "DeclareInitializationPublishEvent",
)


class CallbackTimer:
    """Times Python ``LeafSystem`` callbacks (module docstring)."""

    def __init__(self):
        self.seconds = defaultdict(float)  # id(system) -> exclusive s
        self.calls = defaultdict(int)
        self._systems = {}  # id(system) -> system
        self._stack = []  # child time accumulated per active frame
        self._originals = {}

    def __enter__(self):
        for name in _DECLARERS:
            original = getattr(LeafSystem, name)
            self._originals[name] = original
            setattr(LeafSystem, name, self._declarer(original))
        return self

    def __exit__(self, *exc):
        for name, original in self._originals.items():
            setattr(LeafSystem, name, original)
        self._originals.clear()
        return False

    def reset(self) -> None:
        """Forgets the times so far (e.g. those of building the diagram)."""
        self.seconds.clear()
        self.calls.clear()

    def by_system(self) -> dict[str, float]:
        """Exclusive seconds per system name, largest first."""
        totals = defaultdict(float)
        for key, seconds in self.seconds.items():
            totals[self._systems[key].get_name()] += seconds
        return dict(sorted(totals.items(), key=lambda kv: -kv[1]))

    def total_calls(self) -> int:
        return sum(self.calls.values())

    def _declarer(self, original):
        timer = self

        @functools.wraps(original)
        def declare(system, *args, **kwargs):
            timer._systems[id(system)] = system
            args = [timer._wrap(system, a) for a in args]
            kwargs = {k: timer._wrap(system, v) for k, v in kwargs.items()}
            return original(system, *args, **kwargs)

        return declare

    def _wrap(self, system, value):
        if not callable(value) or isinstance(value, type):
            return value
        key = id(system)
        stack, seconds, calls = self._stack, self.seconds, self.calls

        @functools.wraps(value)
        def timed(*args, **kwargs):
            stack.append(0.0)
            start = time.perf_counter()
            try:
                return value(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                children = stack.pop()
                seconds[key] += elapsed - children
                calls[key] += 1
                if stack:
                    stack[-1] += elapsed

        return timed
