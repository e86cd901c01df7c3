"""The paper's "Analysis Of Results" measured on a stored trace (evaluation layer only).

`forcetrace.tracing.chatter` counts force flips across the band (no truth needed);
`findings` measures the paper's error kinds against a truth: x and y shrink, the broad
distortion a rigid fit leaves, the jaggedness of force thresholding; `chart` draws them.
"""
