"""Test-suite settings shared by every test module.

Hypothesis' per-example deadline (200 ms by default) measures wall time, which on a shared or
loaded CI machine says more about the machine than about the code: speed goals are checked by
the scripts in benchmarks/, never by timed assertions. The property tests keep their example
counts and assertions; only the wall-clock deadline is off.
"""

from hypothesis import HealthCheck, settings

settings.register_profile("forcetrace", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("forcetrace")
