"""Typed errors of the physics package; each says what is wrong and where."""


class PhysicsError(Exception):
    """Base class of the physics package's errors."""


class ModelError(PhysicsError):
    """A character description or MJCF file that cannot be built: names the body or joint."""


class SimulationDivergedError(PhysicsError):
    """The simulation state became invalid (NaN, infinite or huge): names the time and DOF."""

    def __init__(self, time: float, dof_name: str, value: float, reason: str) -> None:
        self.time = time
        self.dof_name = dof_name
        self.value = value
        self.reason = reason
        super().__init__(
            f"simulation diverged at t={time:.4f} s: {reason} in DOF '{dof_name}' (value {value!r})"
        )


class ControlError(PhysicsError):
    """A controller target or parameter that cannot be used: names the joint or channel."""
