"""The kinds of trace plot `forcetrace plot --kind` offers."""

KINDS = ("outline", "force", "error", "all")
