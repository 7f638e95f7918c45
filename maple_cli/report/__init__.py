"""`maple report`: the paper-like success table, learning curves, task sketches and
f_comp, computed from run folders only (never the agent or the environments)."""
