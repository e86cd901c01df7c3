"""Measuring contours: the only reader of a true outline (metrics), inspection against a drawing and the best-fit alignment it uses."""
