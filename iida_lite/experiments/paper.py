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
    "robot_slide": {"dr": (6.30, 0.38), "imaml": (7.21, 2.24), "explicit": None,
              "iida-mean": (3.44, 0.20), "iida-lstm": (3.50, 0.25),
              "iida-transformer": (3.81, 0.08)},
}
TABLE_I_SCALE: dict[str, float] = {"slide_puck": 1e-4, "push_box": 1e-3, "hopper": 1e-3,
                                   "swimmer": 1e-3, "humanoid": 1e-1, "robot_slide": 1e-3}
#: Error reduction of the best IIDA model against the best baseline without parameters (text).
REDUCTION: dict[str, float] = {"slide_puck": 0.84, "push_box": 0.43, "hopper": 0.25,
                               "swimmer": 0.93, "humanoid": 0.72,
                               # not in the text: from the Robot row (IIDA average vs DR)
                               "robot_slide": round(1 - 3.44 / 6.30, 2)}
#: Robot context sweep, trained with 4 points: test MSE x1e-3 at N = 2, 4, 8, 16.
CONTEXT_SWEEP_N = (2, 4, 8, 16)
CONTEXT_SWEEP: dict[str, tuple[float, ...]] = {"iida-mean": (4.5, 4.4, 3.9, 3.8),
                                               "iida-lstm": (6.3, 5.4, 4.7, 4.7),
                                               "iida-transformer": (4.0, 3.6, 3.3, 3.4)}

#: Robot row of Table I, second measure (text of "How well does IIDA adapt in real-world
#: settings?"): mean Euclidean error of the predicted end position on held-out objects, cm.
ROBOT_EUCLIDEAN_CM: dict[str, float] = {"dr": 7.9, "imaml": 8.5, "iida-mean": 5.8,
                                        "iida-lstm": 5.9, "iida-transformer": 6.2}
#: Table II: sliding success rate (%) within 5 cm, 20 goals per test object (tupperware_8oz:
#: the table prints multiples of 1/14), per object and overall.
TABLE_II: dict[str, dict[str, float]] = {
    "sponge": {"dr": 50.0, "imaml": 60.0, "iida-mean": 50.0, "iida-lstm": 50.0,
               "iida-transformer": 65.0},
    "cup_o_noodles": {"dr": 15.0, "imaml": 15.0, "iida-mean": 25.0, "iida-lstm": 40.0,
                      "iida-transformer": 30.0},
    "cloth_hand_cube": {"dr": 60.0, "imaml": 15.0, "iida-mean": 90.0, "iida-lstm": 90.0,
                        "iida-transformer": 95.0},
    "cloth_plastic_bowl_yellow": {"dr": 35.0, "imaml": 20.0, "iida-mean": 50.0,
                                  "iida-lstm": 25.0, "iida-transformer": 45.0},
    "tupperware_8oz": {"dr": 28.6, "imaml": 21.4, "iida-mean": 35.7, "iida-lstm": 42.9,
                       "iida-transformer": 64.3},
    "timer_in_box": {"dr": 25.0, "imaml": 10.0, "iida-mean": 75.0, "iida-lstm": 55.0,
                     "iida-transformer": 65.0},
    "red_bottle_square_up": {"dr": 15.0, "imaml": 5.0, "iida-mean": 40.0, "iida-lstm": 25.0,
                             "iida-transformer": 25.0},
    "first_aid": {"dr": 70.0, "imaml": 15.0, "iida-mean": 50.0, "iida-lstm": 55.0,
                  "iida-transformer": 50.0},
    "foam_red_bowl": {"dr": 50.0, "imaml": 10.0, "iida-mean": 45.0, "iida-lstm": 75.0,
                      "iida-transformer": 55.0},
    "green_cup": {"dr": 65.0, "imaml": 30.0, "iida-mean": 60.0, "iida-lstm": 65.0,
                  "iida-transformer": 60.0},
}
TABLE_II_OVERALL: dict[str, float] = {"dr": 42.6, "imaml": 20.8, "iida-mean": 53.7,
                                      "iida-lstm": 53.9, "iida-transformer": 57.1}
#: Appendix table "Mean euclidean distance error in m for each object" (goal to actual end).
ROBOT_MEAN_DISTANCE_M: dict[str, dict[str, float]] = {
    "sponge": {"dr": 0.0567, "imaml": 0.0544, "iida-mean": 0.0584, "iida-lstm": 0.0629,
               "iida-transformer": 0.0580},
    "cup_o_noodles": {"dr": 0.1049, "imaml": 0.1200, "iida-mean": 0.1029, "iida-lstm": 0.0817,
                      "iida-transformer": 0.1509},
    "cloth_hand_cube": {"dr": 0.0426, "imaml": 0.0767, "iida-mean": 0.0234,
                        "iida-lstm": 0.0288, "iida-transformer": 0.0271},
    "cloth_plastic_bowl_yellow": {"dr": 0.0619, "imaml": 0.1264, "iida-mean": 0.0544,
                                  "iida-lstm": 0.0640, "iida-transformer": 0.0604},
    "tupperware_8oz": {"dr": 0.1711, "imaml": 0.0982, "iida-mean": 0.0540,
                       "iida-lstm": 0.0665, "iida-transformer": 0.0590},
    "timer_in_box": {"dr": 0.0613, "imaml": 0.0935, "iida-mean": 0.0517, "iida-lstm": 0.0650,
                     "iida-transformer": 0.0575},
    "red_bottle_square_up": {"dr": 0.1886, "imaml": 0.1880, "iida-mean": 0.1092,
                             "iida-lstm": 0.1314, "iida-transformer": 0.1009},
    "first_aid": {"dr": 0.1040, "imaml": 0.1169, "iida-mean": 0.0552, "iida-lstm": 0.0480,
                  "iida-transformer": 0.0716},
    "foam_red_bowl": {"dr": 0.0522, "imaml": 0.1108, "iida-mean": 0.0513, "iida-lstm": 0.0428,
                      "iida-transformer": 0.0733},
    "green_cup": {"dr": 0.0624, "imaml": 0.0748, "iida-mean": 0.0503, "iida-lstm": 0.0455,
                  "iida-transformer": 0.0612},
}
#: "You versus IIDA": mean miss (cm) over 5 goals per object, IIDA transformer and three people.
HUMAN_VS_IIDA_CM: dict[str, dict[str, float]] = {
    "green_cup": {"iida-transformer": 8.5, "humans": 19.0},
    "tupperware_8oz": {"iida-transformer": 10.0, "humans": 69.0},
    "cup_o_noodles": {"iida-transformer": 14.0, "humans": 38.0},
}
SUCCESS_RADIUS_M = 0.05
"""A slide succeeds when the object stops within 5 cm of the goal."""

METHODS: tuple[str, ...] = ("dr", "imaml", "explicit", "iida-mean", "iida-lstm",
                            "iida-transformer")
CONTEXT_FREE: tuple[str, ...] = ("dr", "imaml")
IIDA: tuple[str, ...] = ("iida-mean", "iida-lstm", "iida-transformer")
