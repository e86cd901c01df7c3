"""Hardware interfaces the tracer talks to, and their serial-line implementations."""

from forcetrace.hardware.interfaces import Arm, Clock, ForceReading, ForceSensor

__all__ = ["Arm", "Clock", "ForceReading", "ForceSensor"]
