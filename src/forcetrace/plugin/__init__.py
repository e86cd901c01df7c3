"""Plug-in algorithms behind a boundary: `boundary.behind_boundary` wraps a plug-in's strategies,
`watch.PluginWatch` limits each call (time, memory, Ctrl-C). Nothing heavy is imported here, so
the command line can name the defaults without loading the tracing code."""

DEFAULT_STEP_TIMEOUT_S = 3.0
"""Default limit on a plug-in's own time in one strategy call [s] (``--step-timeout``)."""
