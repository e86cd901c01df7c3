"""Metrology on a traced contour (evaluation layer): what the probe ball can reach, the part's
symmetry, datum alignments, coverage and the uncertainty of a deviation.

These modules measure: they read nominal drawings and recorded points, never move the arm.
`forcetrace.evaluation.inspection` composes them into an inspection.
"""
