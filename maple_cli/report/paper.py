"""The paper's final task success rates, for `maple report --paper` to print beside ours.

From the appendix table "Final Task Success Rates (%)" of Nasiriany, Liu and Zhu (MAPLE,
../shared/reference/maple_paper.tex): mean ± std over 5 seeds, 20 evaluation episodes each
at the end of training (about 3M atomic steps a run). Keys are our baseline names and the
robosuite task names our runs record.
"""

from __future__ import annotations

PAPER_SEEDS = 5

_TASKS = ["Lift", "Door", "PickPlaceCan", "Wipe", "Stack", "NutAssemblyRound", "Cleanup",
          "PegInsertion"]  # fmt: skip
# fmt: off
_ROWS: dict[str, list[tuple[float, float]]] = {
    "atomic": [(98.0, 2.4), (0.0, 0.0), (0.0, 0.0), (18.0, 18.3), (38.0, 28.7), (0.0, 0.0),
               (0.0, 0.0), (0.0, 0.0)],
    "flat": [(61.0, 47.8), (100.0, 0.0), (1.0, 2.0), (22.0, 9.8), (98.0, 2.4), (0.0, 0.0),
             (0.0, 0.0), (8.0, 13.6)],
    "open_loop": [(43.0, 43.5), (100.0, 0.0), (81.0, 38.0), (16.0, 4.9), (85.0, 3.2),
                  (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)],
    "dac": [(75.0, 12.7), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
            (0.0, 0.0), (16.0, 32.0)],
    "non_atomic": [(100.0, 0.0), (100.0, 0.0), (100.0, 0.0), (42.0, 9.8), (99.0, 2.0),
                   (93.0, 14.0), (100.0, 0.0), (0.0, 0.0)],
    "maple": [(100.0, 0.0), (100.0, 0.0), (95.0, 7.7), (42.0, 11.7), (98.0, 2.4), (99.0, 2.0),
              (91.0, 5.8), (100.0, 0.0)],
}
# fmt: on

PAPER_SUCCESS: dict[str, dict[str, tuple[float, float]]] = {
    method: dict(zip(_TASKS, row, strict=True)) for method, row in _ROWS.items()
}
"""Per baseline, per task: (mean, std) final success in percent."""
