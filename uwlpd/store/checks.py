"""Checks of trial arrays against the layout, shared by the writer and ``validate``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uwlpd.store.layout import CACHE_PREFIX, REQUIRED_ARRAYS, TRIAL_ARRAYS, allowed_arrays


def array_problems(
    trial_id: str, domain: str, arrays: Mapping[str, Any]
) -> list[str]:
    """Every way ``arrays`` (name -> object with ``shape`` and ``dtype``) breaks the layout.

    Args:
        trial_id: for the messages.
        domain: ``"robot"`` or ``"sim"``.
        arrays: the trial's arrays, names relative to the trial group.

    Returns:
        One message per problem, naming the trial and the array; empty when all is well.
    """
    where = f"trial {trial_id!r}"
    problems = [
        f"{where}: required array {name!r} is missing"
        for name in REQUIRED_ARRAYS[domain] if name not in arrays
    ]
    allowed = allowed_arrays(domain)
    dims: dict[str, int] = {}
    for name in sorted(arrays):
        if name.startswith(CACHE_PREFIX):
            continue
        if name not in allowed:
            problems.append(
                f"{where}: array {name!r} is not part of a {domain} trial; allowed: "
                + ", ".join(allowed) + f" and {CACHE_PREFIX}*"
            )
            continue
        problems.extend(_spec_problems(where, name, arrays[name], dims))
    return problems


def _spec_problems(where: str, name: str, array: Any, dims: dict[str, int]) -> list[str]:
    spec = TRIAL_ARRAYS[name]
    dtype = np.dtype(array.dtype)
    if dtype != spec.dtype:
        unit = f" ({spec.units})" if spec.units else ""
        return [f"{where}: array {name!r} has dtype {dtype}, expected {spec.dtype}{unit}"]
    shape = tuple(int(s) for s in array.shape)
    expected = "(" + ", ".join(str(d) for d in spec.dims) + ")"
    if len(shape) != len(spec.dims):
        return [f"{where}: array {name!r} has shape {shape}, expected {expected}"]
    problems = []
    for axis, (dim, size) in enumerate(zip(spec.dims, shape, strict=True)):
        ok = size == dim if isinstance(dim, int) else dims.setdefault(dim, size) == size
        if not ok:
            want = dim if isinstance(dim, int) else f"{dim}={dims[dim]}"
            problems.append(
                f"{where}: array {name!r} has shape {shape}, expected {expected} with {want} "
                f"(axis {axis})"
            )
    if spec.dims[0] == "T" and shape[0] == 0:
        problems.append(f"{where}: array {name!r} has no frames")
    return problems
