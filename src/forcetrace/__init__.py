"""forcetrace: robot contour tracing with force feedback (Purdue TR-EE 87-8, 1987) in software."""

from forcetrace.errors import ForcetraceError

__version__ = "0.1.0"
__all__ = ["ForcetraceError", "__version__"]
