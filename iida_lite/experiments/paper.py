"""The paper's own numbers, printed beside ours for comparison (never used as results).

Source: Evans, Thankaraj, Pinto, *Context is Everything: Implicit Identification for Dynamics
Adaptation*, ICRA 2022 — Table I, Table II, the context-size paragraph and the appendix.
"""

from __future__ import annotations

#: Table I: test MSE mean and std over 3 seeds, divided by ``TABLE_I_SCALE[task]``.
TABLE_I: dict[str, dict[str, tuple[float, float] | None]] = {
    "slide_puck": {"dr": (18.64, 4.92), "imaml": (17.68, 7.41), "explicit": (3.90, 0.79),
                   "iida-mean": (4.42, 0.80), "iida-lstm": (2.78, 0.55),
                   "iida-transformer": (8.43, 4.22)},
    "push_box": {"dr": (11.79, 4.24), "imaml": (24.19, 0.11), "explicit": (4.95, 1.39),
                 "iida-mean": (6.73, 3.32), "iida-lstm": (7.17, 0.68),
                 "iida-transformer": (9.56, 0.92)},
    "hopper": {"dr": (5.53, 0.57), "imaml": (92.15, 16.88), "explicit": (5.87, 0.65),
               "iida-mean": (4.62, 0.73), "iida-lstm": (4.13, 0.59),
               "iida-transformer": (8.33, 4.23)},
    "swimmer": {"dr": (45.47, 6.15), "imaml": (28.12, 8.20), "explicit": (8.91, 2.47),
                "iida-mean": (1.72, 0.49), "iida-lstm": (10.23, 6.64),
                "iida-transformer": (3.21, 2.47)},
    "humanoid": {"dr": (8.57, 2.50), "imaml": (11.38, 4.03), "explicit": (7.28, 3.17),
                 "iida-mean": (2.39, 0.38), "iida-lstm": (3.04, 0.92),
                 "iida-transformer": (2.34, 0.44)},
    "robot": {"dr": (6.30, 0.38), "imaml": (7.21, 2.24), "explicit": None,
              "iida-mean": (3.44, 0.20), "iida-lstm": (3.50, 0.25),
              "iida-transformer": (3.81, 0.08)},
}
TABLE_I_SCALE: dict[str, float] = {"slide_puck": 1e-4, "push_box": 1e-3, "hopper": 1e-3,
                                   "swimmer": 1e-3, "humanoid": 1e-1, "robot": 1e-3}
#: Error reduction of the best IIDA model against the best baseline without parameters (text).
REDUCTION: dict[str, float] = {"slide_puck": 0.84, "push_box": 0.43, "hopper": 0.25,
                               "swimmer": 0.93, "humanoid": 0.72}
#: Robot context sweep, trained with 4 points: test MSE x1e-3 at N = 2, 4, 8, 16.
CONTEXT_SWEEP_N = (2, 4, 8, 16)
CONTEXT_SWEEP: dict[str, tuple[float, ...]] = {"iida-mean": (4.5, 4.4, 3.9, 3.8),
                                               "iida-lstm": (6.3, 5.4, 4.7, 4.7),
                                               "iida-transformer": (4.0, 3.6, 3.3, 3.4)}

METHODS: tuple[str, ...] = ("dr", "imaml", "explicit", "iida-mean", "iida-lstm",
                            "iida-transformer")
CONTEXT_FREE: tuple[str, ...] = ("dr", "imaml")
IIDA: tuple[str, ...] = ("iida-mean", "iida-lstm", "iida-transformer")
