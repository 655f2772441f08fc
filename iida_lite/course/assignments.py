"""The course as assignments: which chapter each exercise belongs to, its points, and the
written "interpret the experiment" questions with their rubrics.

An exercise scores ``public`` points when its public check (the one in the student's notebook)
passes and ``hidden`` points when the hidden tests of the instructor version pass; a written
question is graded by hand. Every check registered in ``iida_lite.course.exercises`` needs an
entry here (a test enforces it), so a new exercise cannot be handed out without points.

The rubrics are for teachers: they enter only the instructor version of a notebook, inside a
solution region that the student version replaces with "YOUR ANSWER HERE".
"""

from __future__ import annotations

from dataclasses import dataclass

PARTS = ("public", "hidden")


@dataclass(frozen=True)
class Exercise:
    """Points of one exercise: ``public`` for its public check, ``hidden`` for its hidden
    tests (a hidden-test file ``hidden_tests/<name with _>.py`` must exist when > 0)."""

    chapter: str
    public: int = 2
    hidden: int = 3

    def __post_init__(self) -> None:
        if len(self.chapter) != 2 or not self.chapter.isdigit():
            raise ValueError(f"chapter is two digits such as '03'; got {self.chapter!r}")
        if self.public < 0 or self.hidden < 0 or self.public + self.hidden == 0:
            raise ValueError(f"points must be >= 0 and not all zero; got {self}")


EXERCISES: dict[str, Exercise] = {
    "slide-distance": Exercise("00", public=1, hidden=2),
    "ribbon-sample": Exercise("01"),
    "context-sampler": Exercise("02"),
    "mean-encoder": Exercise("03"),
    "order-spread": Exercise("04"),
    "attention-weights": Exercise("05"),
    "conjugate-gradient": Exercise("06"),
    "relabel-step": Exercise("07"),
    "context-free-floor": Exercise("08"),
    "self-consistency": Exercise("09"),
    "cem-update": Exercise("10"),
}


@dataclass(frozen=True)
class Question:
    """A written question, graded by hand: ``prompt`` (markdown) is shown to the student;
    ``rubric`` (markdown) only to the teacher."""

    chapter: str
    key: str
    prompt: str
    points: int
    rubric: str

    @property
    def grade_id(self) -> str:
        return f"q{self.chapter}-{self.key}"


QUESTIONS: tuple[Question, ...] = (
    Question("00", "hidden-e", (
        "In section 1 the same push gives different outcomes. In three or four sentences: why "
        "can no model of $s' = f(s, a)$ alone predict all of them well, and what does IIDA add "
        "to its input?"), 2, (
        "- 1 pt: the outcome depends on the hidden environment $e$ (mass, friction, ...), which "
        "is not part of $(s, a)$; a model of $(s, a)$ alone can only predict an average over "
        "environments.\n"
        "- 1 pt: IIDA adds context points $(s_i, a_i, s'_i)$ from the same environment, from "
        "which an encoder infers a latent $z$ that the model also conditions on.\n"
        "- Common mistake: saying IIDA estimates the physical parameters (it never does).")),
    Question("01", "ribbons", (
        "Why does the course test on parameter *ribbons* that training never saw, instead of "
        "on a random sample of the same parameter box? What would a random split hide?"), 2, (
        "- 1 pt: a random split puts test environments next to training ones, so a model can "
        "interpolate or memorise nearby environments and look better than it generalises.\n"
        "- 1 pt: held-out stripes force extrapolation to genuinely unseen parameter values, "
        "which is the setting of a new object on the robot.")),
    Question("02", "context", (
        "Your context sampler never includes the query transition itself. Explain what a model "
        "could learn if it did, and how that would show up in the test error."), 2, (
        "- 1 pt: with the query in its own context the encoder can copy $s'$ from the context "
        "(a leak of the target), so it learns a lookup instead of identification.\n"
        "- 1 pt: training error becomes very low while error on queries whose transition is not "
        "in the context (test time) stays high: a train/test gap.")),
    Question("03", "pooling", (
        "Look at the figure of error against the number of context points for the average "
        "encoder. Describe the trend and explain it from what averaging does."), 2, (
        "- 1 pt: error falls as context grows and flattens out (diminishing returns); with no "
        "context the model behaves like domain randomisation.\n"
        "- 1 pt: the mean over more points is a less noisy summary of the environment; beyond a "
        "few points the remaining error is what the latent cannot capture.\n"
        "- Accept small non-monotone wiggles in smoke mode (few seeds, short training).")),
    Question("04", "order", (
        "The LSTM encoder's predictions change when the same context is shuffled. Is that a "
        "bug? What does it cost on a set-valued input, and what did variable-N training "
        "change?"), 2, (
        "- 1 pt: not a bug: an RNN reads a sequence, so its output depends on order; on a set "
        "this is spurious variance (the same information gives different predictions).\n"
        "- 1 pt: variable-N training exposes it to other context sizes, so it degrades less at "
        "sizes it was not trained on (compare with the fixed-N curve).")),
    Question("05", "attention", (
        "Why does a transformer encoder *without* positional encodings suit a set of context "
        "points? Describe what the attention map of section 4 shows."), 2, (
        "- 1 pt: self-attention plus pooling without positions is permutation invariant, like "
        "the mean, but can weigh points by relevance.\n"
        "- 1 pt: an honest description of the map (rows are distributions over points; which "
        "points receive weight); no claim that is not visible in the figure.")),
    Question("06", "baselines", (
        "Rank DR, iMAML, explicit identification and IIDA on Slide Puck from the table of "
        "section 4. Which differences would you trust given the seeds you ran, and why?"), 3, (
        "- 1 pt: a ranking read from the student's own table (not the paper's).\n"
        "- 1 pt: the student compares differences with the spread over seeds and calls "
        "differences smaller than it inconclusive.\n"
        "- 1 pt: explains one mechanism (e.g. DR averages over environments; iMAML adapts "
        "weights by gradient steps on the context; explicit ID needs labelled parameters).")),
    Question("07", "relabel", (
        "Relabelling steps the *same* stored state under many environments. Why is that "
        "better for learning identification than collecting separate paths per environment? "
        "Why must body edits go through the spec rather than `model.body_mass`?"), 2, (
        "- 1 pt: the same $(s, a)$ with different $s'$ isolates the effect of $e$: differences "
        "in outcome are caused by the environment alone, not by different states.\n"
        "- 1 pt: a runtime edit of `body_mass` leaves the inertia (and derived quantities) at "
        "their old values; recompiling from the spec keeps the body consistent.")),
    Question("08", "floor", (
        "Compare DR's test error on each body with that body's context-free floor. What does "
        "the gap (or its absence) tell you about how much context can help there?"), 2, (
        "- 1 pt: DR cannot go below the floor (the spread of $s'$ across environments at the "
        "same $(s, a)$); when DR sits near the floor, the remaining error is due to $e$.\n"
        "- 1 pt: a body whose floor is small leaves little for context to gain (e.g. the "
        "student's observation that Hopper gains least), a large floor leaves room for IIDA.")),
    Question("09", "latent", (
        "Does IIDA identify environments? Argue from self-consistency and the linear probe, "
        "and say what neither can show."), 3, (
        "- 1 pt: self-consistency well above the chance level of the split means latents of the "
        "same environment cluster.\n"
        "- 1 pt: the probe shows which physical parameters are linearly decodable from $z$ "
        "(others may be encoded non-linearly or not needed for prediction).\n"
        "- 1 pt: a limit: neither shows that $z$ equals the physical parameters, and smoke-mode "
        "numbers are from tiny models and few seeds.")),
    Question("10", "cem", (
        "In Table II on the simulated arm, how does the context size change how close CEM "
        "lands to the goal? Why does CEM keep part of its old distribution (alpha)?"), 2, (
        "- 1 pt: with more context points the model's predictions of the new object improve, "
        "so planned slides land closer (or the student explains why their smoke run is too "
        "small to show it).\n"
        "- 1 pt: smoothing with alpha keeps the search from collapsing onto a few early elites "
        "(premature convergence).")),
)


def max_points(exercise: str, part: str) -> int:
    """Points of ``exercise``'s ``part`` (``"public"`` or ``"hidden"``)."""
    if part not in PARTS:
        raise ValueError(f"part is one of {PARTS}; got {part!r}")
    if exercise not in EXERCISES:
        raise KeyError(f"exercise {exercise!r} has no points: add it to EXERCISES in "
                       f"iida_lite/course/assignments.py (known: {sorted(EXERCISES)})")
    return getattr(EXERCISES[exercise], part)


def questions(chapter: str) -> list[Question]:
    """The written questions of ``chapter`` (e.g. ``"03"``), in order."""
    return [q for q in QUESTIONS if q.chapter == chapter]
