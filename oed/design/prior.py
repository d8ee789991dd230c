"""What ``oed diagnose`` found, as the prior of the next design (``oed design --prior REPORT.json``).

The next experiment is designed for the model the data asked for: the report's mass, centre
of mass and inertia (those its log made identifiable) become the nominal object, the effects
it added become nuisance parameters (:mod:`oed.design.nuisance`), and its residual noise the
design's noise. Reading and validation only: no CasADi, no solver.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from oed.design.nuisance import NUISANCE_EFFECTS
from oed.errors import SpecError
from oed.spec import NoiseSpec, Spec


@dataclass(frozen=True)
class Prior:
    """The parts of a diagnose report that the next design uses (SI units, sensor frame).

    ``mass``, ``com``, ``inertia`` (about the COM, 3×3) are None where the report's log did not
    make them identifiable; ``effects`` are the names of the effects it added, in its order;
    ``noise`` the residual standard deviations per axis (force N ×3, torque N·m ×3), or None.
    """

    source: str
    mass: float | None
    com: tuple[float, float, float] | None
    inertia: tuple[tuple[float, ...], ...] | None
    effects: tuple[str, ...]
    noise: tuple[float, ...] | None

    @property
    def nuisance(self) -> tuple[str, ...]:
        """The effects a design can marginalise (a flexible mode is not one)."""
        return tuple(name for name in self.effects if name in NUISANCE_EFFECTS)

    @property
    def ignored_effects(self) -> tuple[str, ...]:
        return tuple(name for name in self.effects if name not in NUISANCE_EFFECTS)


def _number(value, source: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SpecError(source, key, f"expected a finite number, got {value!r}")
    return float(value)


def _vector(value, source: str, key: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != length:
        raise SpecError(source, key, f"expected a list of {length} numbers, got {value!r}")
    return tuple(_number(v, source, f"{key}[{k}]") for k, v in enumerate(value))


def read_prior(path: str | Path) -> Prior:
    """Read a ``report.json`` written by ``oed diagnose``; raises :class:`SpecError` naming the
    file and the key that is missing or malformed."""
    source = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(source, "", f"cannot read the report ({exc.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SpecError(source, "", f"not a JSON report of oed diagnose ({exc})") from None
    if not isinstance(data, dict):
        raise SpecError(source, "", "expected a JSON object (the report.json of oed diagnose)")
    for key in ("effects", "after", "identifiable"):
        if key not in data:
            raise SpecError(source, key, "missing; expected the report.json that oed diagnose writes")
    effects = data["effects"]
    if not isinstance(effects, list) or not all(isinstance(e, dict) and isinstance(e.get("name"), str)
                                                for e in effects):
        raise SpecError(source, "effects", "expected a list of {\"name\": ..., \"parameters\": ...}")
    after, identifiable = data["after"], data["identifiable"]
    if not isinstance(after, dict):
        raise SpecError(source, "after", f"expected an object with mass, com and inertia, got {after!r}")
    if not isinstance(identifiable, dict):
        raise SpecError(source, "identifiable", f"expected an object, got {identifiable!r}")
    for key in ("mass", "com", "inertia"):
        if not isinstance(identifiable.get(key), bool):
            raise SpecError(source, f"identifiable.{key}", f"expected true or false, got "
                            f"{identifiable.get(key)!r}")
        if key not in after:
            raise SpecError(source, f"after.{key}", "missing")
    mass = _number(after["mass"], source, "after.mass") if identifiable["mass"] else None
    if mass is not None and mass <= 0:
        raise SpecError(source, "after.mass", f"expected a positive mass, got {mass!r}")
    com = _vector(after["com"], source, "after.com", 3) if identifiable["com"] else None
    inertia = None
    if identifiable["inertia"]:
        rows = after["inertia"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise SpecError(source, "after.inertia", f"expected a 3×3 list, got {rows!r}")
        inertia = tuple(_vector(row, source, f"after.inertia[{i}]", 3) for i, row in enumerate(rows))
    noise = None
    if "noise_sigma" in after:
        noise = _vector(after["noise_sigma"], source, "after.noise_sigma", 6)
        if min(noise) <= 0:
            raise SpecError(source, "after.noise_sigma",
                            f"expected positive standard deviations, got {noise}")
    return Prior(source=source, mass=mass, com=com, inertia=inertia,
                 effects=tuple(e["name"] for e in effects), noise=noise)


def apply_prior(spec: Spec, prior: Prior) -> tuple[Spec, list[str]]:
    """The spec with the prior's object, noise and nuisance effects: (new spec, notes for the user).

    Identifiable quantities replace the spec's nominal ones; the others stay as the spec has
    them. The nuisance effects are the spec's and the prior's together. The noise becomes the
    report's residual RMS over the force axes and over the torque axes.
    """
    notes = []
    mass = prior.mass if prior.mass is not None else spec.object.mass
    com = prior.com if prior.com is not None else spec.object.com
    inertia = spec.object.inertia
    if prior.inertia is not None:
        candidate = np.asarray(prior.inertia)
        eigenvalues = np.linalg.eigvalsh(0.5 * (candidate + candidate.T))
        if eigenvalues[0] > 0:
            inertia = prior.inertia
        else:
            notes.append("the report's inertia is not positive definite; the spec's nominal inertia is kept")
    kept = [name for name, value in (("mass", prior.mass), ("com", prior.com), ("inertia", prior.inertia))
            if value is None]
    if kept:
        notes.append(f"the report's log did not identify {', '.join(kept)}; the spec's nominal value is kept")
    if prior.ignored_effects:
        notes.append(f"{', '.join(prior.ignored_effects)} cannot be marginalised by a design and is left out")
    noise = spec.noise
    if prior.noise is not None:
        sigma = np.asarray(prior.noise)
        noise = NoiseSpec(force=float(np.sqrt(np.mean(sigma[:3] ** 2))),
                          torque=float(np.sqrt(np.mean(sigma[3:] ** 2))))
    nuisance = tuple(name for name in NUISANCE_EFFECTS if name in spec.nuisance or name in prior.nuisance)
    new = dataclasses.replace(spec, object=dataclasses.replace(spec.object, mass=mass, com=tuple(com),
                                                               inertia=tuple(inertia)),
                              noise=noise, nuisance=nuisance)
    return new, notes
