"""The one tracing loop and the strategies algorithms are made of.

    strategies  the protocols (Kinematics, ForceHold, Stepper, LossRecovery, Finisher), Algorithm
    config      TraceConfig, the loop's (and the paper's) parameters
    result      TraceResult, TraceStopped
    paper       the paper's strategies: the `paper` baseline
    io          TraceIO: moves, reads, events, records (monitor, watchdog, recording)
    recovery    Recovery: lock-ups, jams, watchdog, re-approach, park
    stopping    the stopping circle (Figure 9)
    loop        run_algorithm: initialise, approach, hold, record, step
"""
