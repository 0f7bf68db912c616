"""Test helper: the numeric fields of a lockstep message by dotted path (as
``lockstep.CdrTemplate`` names them), and random values for them."""
from __future__ import annotations

import random


def field_value(msg, path: str):
    """The field ``path`` (dotted, e.g. ``wrench.force.z``) of the message ``msg``."""
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def random_field_values(template, fields: list[str], rnd: random.Random, bound: float = 1e6,
                        random_bools: bool = True) -> list:
    """A random value for each field of ``template`` in ``fields``, of the field's type:
    a bool (random, or True without ``random_bools``), an int in [0, 10^6) (in [0, 3) for
    ``mode`` and ``method``, the enumerations), a float in [-bound, bound], or a list of
    such floats of the template's array length."""
    values = []
    for f in fields:
        cur = field_value(template, f)
        if isinstance(cur, bool):
            values.append(rnd.random() < 0.5 if random_bools else True)
        elif isinstance(cur, int):
            values.append(rnd.randrange(0, 3) if f in ("mode", "method") else rnd.randrange(0, 10**6))
        elif isinstance(cur, float):
            values.append(rnd.uniform(-bound, bound))
        else:
            values.append([rnd.uniform(-bound, bound) for _ in range(len(cur))])
    return values
