"""The original code's way of varying Hopper and Swimmer: runtime edits of a compiled model.

The original IIDA code changed a body's parameters *in place* on the compiled model (mujoco-py):
a mass by writing ``model.body_mass[b]``, a "length" by writing the capsule radius
``model.geom_size[g, 0]``, then ``mj_setConst``. Neither edit recomputes what MuJoCo's compiler
derives from the geometry:

* ``body_mass`` without ``body_inertia``: the link gets a new mass but keeps the nominal
  rotational inertia -- a body no solid of that shape can be. The legacy fluid model (Swimmer)
  sizes each body's equivalent drag box from ``inertia / mass``, so the mass edit also changes
  the drag area (by ``sqrt(m_nominal / m)`` per side: 0.89x to 1.19x over the Swimmer's
  25-45 kg).
* ``geom_size`` without mass or inertia: the radius changes collision shapes (Hopper) but
  neither mass, inertia nor fluid drag, so on the contact-free Swimmer it changes **nothing**.

``iida_lite.envs.bodies`` edits through ``MjSpec`` and recompiles instead, so mass, inertia and
drag follow the geometry. This module rebuilds the original edits, only to measure what they did
to the data (notebook 08: they make Swimmer environments differ several times more than
physically consistent edits do, which is part of why the paper's Swimmer gains so much from
context). Never use these models to make data sets.
"""

from __future__ import annotations

import mujoco
import numpy as np

from iida_lite.envs.bodies import BodyFamily

#: Families whose every parameter is a link mass (``<link>_mass``) or capsule radius
#: (``<link>_radius``) of a one-capsule link, i.e. those the original edited this way.
SUPPORTED: tuple[str, ...] = ("hopper", "swimmer")


def original_code_models(family: BodyFamily, params: np.ndarray) -> list[mujoco.MjModel]:
    """One runtime-edited copy of the nominal model per row of ``params (E, dp)`` (physical
    units: kg, m), edited as the original code did: ``body_mass`` and ``geom_size[:, 0]`` of
    each link written in place, then ``mj_setConst``.

    Raises ``ValueError`` for a family outside ``SUPPORTED`` or parameters that fail the
    family's shape and range checks, before any model is built.
    """
    if family.name not in SUPPORTED:
        raise ValueError(f"original-code edits exist for {list(SUPPORTED)}, not "
                         f"{family.name!r}")
    arr = family.space.validate(params)
    if arr.ndim != 2:
        raise ValueError(f"params must have shape (E, {family.space.dim}); got {arr.shape}")
    nominal = family.nominal_model
    targets = []
    for p in family.space.params:
        link, kind = p.name.rsplit("_", 1)
        body = nominal.body(link)
        if kind == "mass":
            targets.append(("body_mass", body.id))
        elif kind == "radius":
            targets.append(("geom_size", int(nominal.body_geomadr[body.id])))
        else:
            raise ValueError(f"{family.name}: parameter {p.name!r} is neither a mass nor a "
                             "radius")
    models = []
    for row in arr:
        model = nominal.__copy__()
        for (field, index), value in zip(targets, row, strict=True):
            if field == "body_mass":
                model.body_mass[index] = value
            else:
                model.geom_size[index, 0] = value
        mujoco.mj_setConst(model, mujoco.MjData(model))
        models.append(model)
    return models
