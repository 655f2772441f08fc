""""You versus IIDA": slide an unseen object to a goal, knowing only four of its slides.

The paper asked three volunteers to slide three objects to five goals each after 30 s of play;
per object (green_cup, tupperware_8oz, cup_o_noodles) the people missed by 19, 69 and 38 cm on
average, IIDA (transformer) by 8.5, 10 and 14 cm. Here the student sees the four context slides
of an unseen test object (arrows from start to end, with the action of each), picks a push
angle and a velocity, and the simulated arm executes it; then IIDA picks its action with CEM
from the same four slides and the arm executes that from the same start. A round scores the
two misses.

``SlideGame(model, datasets, method=...)`` holds the object, its context and the goals;
``play(angle, velocity)`` runs one round; ``draw(ax)`` draws the table; ``widget()`` returns
ipywidgets controls with one figure that redraws after every round, or, without a front end
(``interactive=False`` or no ipywidgets), plays one scripted demo round (not counted as the
student's) and draws it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from iida_lite.data.context import ContextDataset
from iida_lite.experiments import paper
from iida_lite.models.registry import MODEL_REGISTRY
from iida_lite.planning import CEMConfig, PlannerConfig, VelocityBox
from iida_lite.planning.trial import given_action, model_chooser, place, run_trial
from iida_lite.robot.catalogue import TABLE_BOUNDS
from iida_lite.robot.collect import limits_from_bounds
from iida_lite.robot.dataset import ROBOT_LOG
from iida_lite.robot.factory import make_robot
from iida_lite.robot.log import read_log
from iida_lite.style import method_color, method_label


@dataclass
class Round:
    """One round: the true start both slides began from, the goal, both actions and where the
    object stopped (m); ``demo`` marks a scripted round (the mean action of the context slides),
    which is not the student's and does not count in the student's score."""

    start: np.ndarray
    goal: np.ndarray
    you: tuple[float, float]
    you_end: np.ndarray
    iida: tuple[float, float]
    iida_end: np.ndarray
    demo: bool = False

    @property
    def misses_cm(self) -> tuple[float, float]:
        return (100 * float(np.linalg.norm(self.you_end - self.goal)),
                100 * float(np.linalg.norm(self.iida_end - self.goal)))


@dataclass
class SlideGame:
    """The game on one unseen test object (see the module docstring).

    Args:
        model: a trained IIDA model (or any Table I model) of ``robot_slide``.
        datasets: ``{"train", "val", "test"}`` of ``robot_slide`` (``task_datasets``).
        method: keyword, required: the registry name of ``model``, named in the score and on
            the table (the paper's people played against IIDA with the transformer encoder,
            ``"iida-transformer"``: chapter 10 plays that one too).
        object_name: a test object (default: the first of the paper's human comparison).
        n_context: context slides shown to both players (the paper's robot: 4).
        seed: draws the context and the arm's noise.
        use_camera: locate the object in rendered frames (slower) or read the simulator.
    """

    model: Any
    datasets: dict[str, ContextDataset]
    object_name: str = "green_cup"
    method: str = field(kw_only=True)
    n_context: int = 4
    seed: int = 0
    use_camera: bool = False
    rounds: list[Round] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.method not in MODEL_REGISTRY:
            raise ValueError(f"unknown method {self.method!r}; allowed: {sorted(MODEL_REGISTRY)}")
        test = self.datasets["test"]
        names = list(test.meta["object_names"])
        if self.object_name not in names:
            raise ValueError(f"unknown test object {self.object_name!r}; the test objects are "
                             f"{names}")
        self.env = names.index(self.object_name)
        idx = np.flatnonzero(test.env_ids == self.env)
        rng = np.random.default_rng([self.seed, self.env])
        perm = rng.permutation(idx)
        self.context_idx = perm[:self.n_context]
        self.goal_idx = perm[self.n_context:]
        self.context = test.points()[self.context_idx]
        log = read_log(ROBOT_LOG)
        bounds = log.bounds()[self.object_name]
        arm = log.header.get("robot", {})
        self.robot = make_robot("sim", seed=self.seed, preset=arm.get("preset"),
                                use_camera=self.use_camera,
                                catalogue_seed=arm.get("catalogue_seed", 0),
                                task_version=int(log.header.get("task_version", 1)))
        self.robot.connect()
        self.robot.set_object(self.robot.catalogue.get(self.object_name))
        self.robot.set_limits(limits_from_bounds(self.robot.base_limits, bounds))
        self.box = VelocityBox.from_limits(self.robot.limits)
        self.planner = PlannerConfig(CEMConfig(population=200, elites=20, iterations=5))

    # ------------------------------------------------------------------ playing
    @property
    def next_goal(self) -> tuple[np.ndarray, np.ndarray]:
        """``(start, goal)`` of the next round (m): a held-out slide's start and end."""
        test = self.datasets["test"]
        q = self.goal_idx[len(self.rounds) % len(self.goal_idx)]
        return test.states[q].astype(float), test.next_states[q].astype(float)

    def velocity_range(self, angle: float) -> tuple[float, float]:
        """Allowed velocities (m/s) at ``angle`` (rad) for this object."""
        return self.robot.limits.v_min, float(self.robot.limits.v_max(angle))

    def play(self, angle: float, velocity: float, *, demo: bool = False) -> Round:
        """One round: your ``(angle rad, velocity m/s)`` (clipped into the object's limits),
        then IIDA's CEM choice; both slide the object from the same true start (placed once,
        with the preset's placement noise), and IIDA plans from the camera's look at it.
        ``demo``: a scripted round, kept out of your score."""
        if not (math.isfinite(angle) and math.isfinite(velocity)):
            raise ValueError(f"angle and velocity must be finite; got {angle}, {velocity}")
        start, goal = self.next_goal
        seen = place(self.robot, start)  # one placement, both players slide from it exactly
        true_start = self.robot.true_object_xy()
        you = self.robot.limits.clip((angle, velocity))
        players = {"you": given_action((you.angle, you.velocity)),
                   "iida": model_chooser(self.model, self.context, self.box, self.planner,
                                         seed=len(self.rounds))}
        trials = {who: run_trial(self.robot, goal, choose, paper.SUCCESS_RADIUS_M, seen=seen,
                                 exact_start=true_start, judge="true")
                  for who, choose in players.items()}
        iida = tuple(trials["iida"]["action"])
        rnd = Round(true_start, goal, (you.angle, you.velocity),
                    np.asarray(trials["you"]["end_true"]), iida,
                    np.asarray(trials["iida"]["end_true"]), demo)
        self.rounds.append(rnd)
        return rnd

    @property
    def label(self) -> str:
        """The opponent's name: ``"IIDA (<encoder>)"`` for a context model, else its label."""
        return method_label(self.method)

    def score(self) -> str:
        """Mean misses over *your* rounds (scripted demo rounds apart), and the paper's people
        and IIDA for this object."""
        yours = [r for r in self.rounds if not r.demo]
        demos = [r for r in self.rounds if r.demo]
        if yours:
            you, iida = np.mean([r.misses_cm for r in yours], axis=0)
            text = (f"after {len(yours)} round(s) of yours: you miss by {you:.1f} cm on "
                    f"average, {self.label} by {iida:.1f} cm (success radius "
                    f"{100 * paper.SUCCESS_RADIUS_M:.0f} cm)")
        else:
            text = "no round of yours yet"
        if demos:
            you, iida = demos[-1].misses_cm
            text += (f"; the demo round (the context slides' mean action, not yours) missed by "
                     f"{you:.1f} cm, {self.label} by {iida:.1f} cm")
        ref = paper.HUMAN_VS_IIDA_CM.get(self.object_name)
        if ref:
            text += (f"; on the real {self.object_name} the paper's three people missed by "
                     f"{ref['humans']:.0f} cm on average, IIDA (transformer) by "
                     f"{ref['iida-transformer']:.1f} cm")
        return text

    # ------------------------------------------------------------------ drawing
    def draw(self, ax: Any) -> None:
        """The table: context slides (grey arrows, numbered, their actions listed beside the
        table), the goal with its 5 cm circle, and the last round's two end positions."""
        import matplotlib.patches as mpatches

        x0, x1, y0, y1 = TABLE_BOUNDS
        ax.clear()
        ax.add_patch(mpatches.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="0.6"))
        seen = []  # numbered midway along each arrow, listed beside the table: no label overlaps
        for k, p in enumerate(self.context, start=1):
            ax.annotate("", xy=p[4:6], xytext=p[0:2],
                        arrowprops={"arrowstyle": "->", "color": "0.55", "lw": 1.2})
            mid = (p[0:2] + p[4:6]) / 2  # midway: the tips crowd around the goal
            ax.annotate(str(k), mid, xytext=(4, -4), textcoords="offset points", fontsize=8,
                        color="0.3", bbox={"boxstyle": "circle,pad=0.15", "fc": "white",
                                           "ec": "0.6", "lw": 0.6})
            seen.append(f"{k}: {math.degrees(p[2]):.0f}°, {p[3]:.2f} m/s")
        ax.text(1.03, 0.42, "slides seen (angle, velocity)\n" + "\n".join(seen),
                transform=ax.transAxes, fontsize=8, va="top", color="0.25")
        start, goal = (self.rounds[-1].start, self.rounds[-1].goal) if self.rounds else \
            self.next_goal
        ax.plot(*start, "s", color="k", ms=6, label="start")
        ax.add_patch(mpatches.Circle(goal, paper.SUCCESS_RADIUS_M, fill=False, color="g",
                                     ls="--"))
        ax.plot(*goal, "*", color="g", ms=12, label="goal (5 cm circle)")
        if self.rounds:
            r = self.rounds[-1]
            you, iida = r.misses_cm
            who = "demo (mean context action)" if r.demo else "you"
            ax.plot(*r.you_end, "o", color="#E69F00", ms=8, label=f"{who}: {you:.1f} cm")
            ax.plot(*r.iida_end, "o", color=method_color(self.method), ms=8,
                    label=f"{self.label}: {iida:.1f} cm")
        ax.set(xlim=(x0 - 0.02, x1 + 0.02), ylim=(y0 - 0.02, y1 + 0.02), aspect="equal",
               xlabel="x [m]", ylabel="y [m]",
               title=f"{self.object_name}: four slides seen (grey), reach the goal")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)

    def scripted_round(self) -> Round:
        """A demo round without a student (not in the student's score): the mean action of
        the four context slides."""
        angle, velocity = self.context[:, 2].mean(), self.context[:, 3].mean()
        return self.play(float(angle), float(velocity), demo=True)

    def figure(self) -> Any:
        """A new figure of the table (closed for pyplot: display it yourself)."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8.5, 4.6))
        self.draw(ax)
        plt.close(fig)
        return fig

    def widget(self, interactive: bool | None = None) -> Any:
        """One scripted round drawn as one figure, then (with ipywidgets) controls below it:
        angle in degrees, velocity in m/s and a button; every click plays a round and redraws
        that same figure in place (``display_id``), so JupyterLab shows one figure and a run
        without a front end (nbmake) still shows the drawn round. Returns the controls, or the
        figure without ipywidgets / with ``interactive=False``."""
        from IPython.display import display

        try:
            import ipywidgets as w  # optional: without it the figure alone is the answer
        except ImportError:
            interactive = False
        self.scripted_round()
        print(self.score())
        if interactive is False:
            return self.figure()
        handle = display(self.figure(), display_id=True)
        lim = self.robot.limits
        angle = w.FloatSlider(value=90.0, min=math.degrees(lim.angle_min),
                              max=math.degrees(lim.angle_max), step=1.0, description="angle (°)",
                              readout_format=".0f", style={"description_width": "80px"})
        lo, hi = self.velocity_range(math.radians(90.0))
        vel = w.FloatSlider(value=0.5 * (lo + hi), min=lo, max=hi, step=0.005,
                            description="velocity (m/s)", readout_format=".3f",
                            style={"description_width": "100px"})
        button = w.Button(description="slide!", button_style="primary")
        status = w.HTML(value="pick an angle and a velocity, then slide")

        def on_angle(change: dict) -> None:  # the velocity range depends on the angle
            lo, hi = self.velocity_range(math.radians(change["new"]))
            vel.max = max(hi, vel.min)
            vel.min = lo

        def on_slide(_: Any) -> None:
            self.play(math.radians(angle.value), vel.value)
            status.value = self.score()
            if handle is not None:
                handle.update(self.figure())

        angle.observe(on_angle, names="value")
        button.on_click(on_slide)
        return w.VBox([w.HBox([angle, vel, button]), status])

    def close(self) -> None:
        """Disconnect the simulated arm."""
        self.robot.disconnect()
