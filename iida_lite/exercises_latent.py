"""The check of notebook 08's exercise ("self-consistency"); importing this module registers it.

    import iida_lite.exercises_latent  # noqa: F401  (registers the check)
    from iida_lite.exercises import check
    check("self-consistency", my_self_consistency)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from iida_lite.exercises import ExerciseError, register
from iida_lite.latent import self_consistency


def _cases() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Latents where the right answer is neither 0 nor 1, and labels that are not 0..E-1."""
    rng = np.random.default_rng(2024)
    cases = []
    for n_envs, per_env, spread in ((10, 20, 0.6), (6, 7, 1.0), (4, 30, 0.25)):
        centres = rng.normal(size=(n_envs, 5))
        labels = rng.permutation(np.repeat(3 * np.arange(n_envs) + 7, per_env))  # shuffled
        z = centres[(labels - 7) // 3] + spread * rng.normal(size=(labels.size, 5))
        cases.append((f"{n_envs} envs x {per_env} latents", z, labels))
    labels = np.repeat(np.arange(8), 5)
    cases.append(("random latents", rng.normal(size=(40, 3)), labels))
    return cases


@register("self-consistency")
def check_self_consistency(fn: Callable[[np.ndarray, np.ndarray], float]) -> str:
    """Compare ``fn(z, labels)`` with the package's ``self_consistency`` on fresh latents."""
    for what, z, labels in _cases():
        want = self_consistency(z, labels)
        try:
            got = float(fn(z.copy(), labels.copy()))
        except (TypeError, ValueError) as err:
            raise ExerciseError(f"{what}: return one number (the success rate); got an error "
                                f"{type(err).__name__}: {err}") from err
        if not np.isfinite(got) or not 0.0 <= got <= 1.0:
            raise ExerciseError(f"{what}: a success rate lies in [0, 1]; got {got}")
        if got == 1.0 and want < 1.0:
            raise ExerciseError(f"{what}: you got 1.0: each latent found itself as its nearest "
                                "neighbour. Set a latent's distance to itself to +inf")
        if abs(got - want) > 1e-9:
            raise ExerciseError(f"{what}: got {got:.4f}, expected {want:.4f}. For each latent find "
                                "the nearest *other* latent (Euclidean) and count a success when "
                                "both have the same label; return the fraction of successes")
    return "Self-consistency = how often the nearest other latent comes from the same environment."
