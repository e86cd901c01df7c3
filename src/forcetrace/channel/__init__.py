"""The motion channel: the one component through which a job moves the arm and reads the force
(`MotionChannel`). See `forcetrace.channel.channel`.

    >>> channel = MotionChannel(guarded_arm, ws.sensor, geometry=ws.nominal_geometry)  # doctest: +SKIP
    >>> channel.go_over(p_target, safe_z_m=0.09)  # doctest: +SKIP
"""

from forcetrace.channel.channel import (CONTACT_STEP_M, CONTACT_SUB_STEP_M, FREE_LIMIT_N, LIFT_TOLERANCE_M, UNLOADED_N, WAITING_AFTER_S,
                                        WATCH_STEP_M, MotionChannel, StopReport, stopped_text)

__all__ = ["CONTACT_STEP_M", "CONTACT_SUB_STEP_M", "FREE_LIMIT_N", "LIFT_TOLERANCE_M", "UNLOADED_N", "WAITING_AFTER_S", "WATCH_STEP_M",
           "MotionChannel", "StopReport", "stopped_text"]
