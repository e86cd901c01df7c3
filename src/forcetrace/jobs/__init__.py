"""Jobs a person starts: a trace with the part library (every point committed)."""
