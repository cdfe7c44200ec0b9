"""Objectives g(features) for Bayesian optimisation of rho (BO maximises).

An objective turns the force features of one excision (DESIGN "Force model F
and features") into one number, larger is better:

| NAME                          | objective                                                  |
|-------------------------------|------------------------------------------------------------|
| ``Smoothness``                | same as ``max:Smoothness``                                 |
| ``max:FEATURE``               | g = f                                                      |
| ``min:FEATURE``               | g = −f                                                     |
| ``match:FEATURE:SUBJECT``     | g = −|f − f_SUBJECT| (a human trial's value, e.g. ``SA``)   |
| ``match:FEATURE:surgeons``    | … target = mean over the surgeons (``trainees`` likewise)  |
| ``match:FEATURE=VALUE``       | … target = VALUE (or ``match:FEATURE`` with ``--target``)  |
| ``match:SUBJECT``             | g = −‖z − z_SUBJECT‖ over the four model features          |
| ``match:surgeons``            | … target = mean z over the surgeons (``trainees`` likewise)|
| ``expert:A``                  | g = 1-NN regression of expert A's score (0..3)             |

FEATURE is one of Amplitude, Consistency, Smoothness, Energy, Confidence (the raw
value), or the same with a ``_z`` suffix (``Smoothness_z``: z-scored against the
human reference population). Names are case-insensitive.

The match objective is the negative absolute distance, so its value reads in the
feature's own units (−0.02: 0.02 away from the target) and peaks, at 0, exactly
at the target.

Subject match (``match:SUBJECT``, issue 20): the whole force profile of one human
trial, not one feature. g = −d with

    d = √(Σ_{f ∈ A, C, S, E} (z_f − z_f,SUBJECT)²),

z the z-scores of Amplitude, Consistency, Smoothness and Energy (the four features
the HMM gives; Confidence is a combination of two of them and would count them
twice) against the 18 human trials, so one unit is one human standard deviation
along every axis. ``match:surgeons`` / ``match:trainees`` take the target as the mean
z of the group's trials. It is the distance by which :mod:`cutctl.optimise.coverage`
judges how near the robot comes to each human.

Expert objective: 1-nearest-neighbour regression of the expert's score on
(Amplitude, Consistency) over the 15 expert-scored human trials. The distance is
Euclidean in **z-scored** features (z against the 18-trial human reference, the
same z the feature extractor reports), so that one unit along either axis is one
human standard deviation and neither axis dominates through its units. A tie in
distance goes to the lower trial index (deterministic).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from cutctl.errors import InputError
from cutctl.forces.feature_names import FEATURE_NAMES, MODEL_FEATURES

Z_SUFFIX = "_z"
EXPERT_FEATURES: tuple[str, str] = ("Amplitude", "Consistency")
GROUP_TARGETS = ("surgeons", "trainees")

VALID_FORMS = ("FEATURE", "max:FEATURE", "min:FEATURE", "match:FEATURE:SUBJECT",
               "match:FEATURE:surgeons|trainees", "match:FEATURE=VALUE", "match:SUBJECT",
               "match:surgeons|trainees", "expert:A|B|C|D")


class FeatureValues(Protocol):
    """Anything with raw and z-scored feature dicts (e.g. ``FeatureResult``)."""

    @property
    def raw(self) -> Mapping[str, float]: ...

    @property
    def z(self) -> Mapping[str, float]: ...


class ReferenceLike(Protocol):
    """The parts of ``cutctl.forces.reference.HumanReference`` that objectives use."""

    @property
    def features(self) -> Mapping[str, np.ndarray]: ...

    @property
    def z(self) -> Mapping[str, np.ndarray]: ...

    @property
    def subjects(self) -> np.ndarray: ...

    @property
    def is_surgeon(self) -> np.ndarray: ...

    @property
    def expert_scores(self) -> np.ndarray: ...

    @property
    def expert_names(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Features:
    """Plain feature values (raw and z-scored), keyed by feature name."""

    raw: Mapping[str, float]
    z: Mapping[str, float]


@dataclass(frozen=True)
class FeatureKey:
    """One feature, raw or z-scored."""

    name: str  # one of FEATURE_NAMES
    zscored: bool = False

    @property
    def label(self) -> str:
        """``Smoothness`` or ``Smoothness_z``."""
        return self.name + (Z_SUFFIX if self.zscored else "")

    def value(self, features: FeatureValues) -> float:
        """The feature's value in ``features``."""
        table = features.z if self.zscored else features.raw
        return float(table[self.name])

    def reference_values(self, reference: ReferenceLike) -> np.ndarray:
        """The (18,) human reference values of this feature."""
        table = reference.z if self.zscored else reference.features
        return np.asarray(table[self.name], dtype=np.float64)


class Objective(ABC):
    """Base class: ``score(features)`` is maximised by BO."""

    @property
    @abstractmethod
    def spec(self) -> str:
        """Canonical NAME of the objective (parses back to the same objective)."""

    @abstractmethod
    def score(self, features: FeatureValues) -> float:
        """Objective value of one trial's features (higher is better)."""

    def describe(self) -> dict[str, Any]:
        """JSON-able description (goes into journals and results)."""
        return {"spec": self.spec}


@dataclass(frozen=True)
class FeatureObjective(Objective):
    """Maximise (sign = +1) or minimise (sign = −1) one feature: g = sign · f."""

    feature: FeatureKey
    sign: float

    @property
    def spec(self) -> str:
        return ("max:" if self.sign > 0 else "min:") + self.feature.label

    def score(self, features: FeatureValues) -> float:
        return self.sign * self.feature.value(features)

    def describe(self) -> dict[str, Any]:
        return {"spec": self.spec, "kind": "max" if self.sign > 0 else "min",
                "feature": self.feature.label}


@dataclass(frozen=True)
class MatchObjective(Objective):
    """Match one feature to a target: g = −|f − target| (0 at the target)."""

    feature: FeatureKey
    target: float
    target_source: str  # subject id, group name or "value"

    @property
    def spec(self) -> str:
        if self.target_source == "value":
            return f"match:{self.feature.label}={self.target!r}"
        return f"match:{self.feature.label}:{self.target_source}"

    def score(self, features: FeatureValues) -> float:
        return -abs(self.feature.value(features) - self.target)

    def describe(self) -> dict[str, Any]:
        return {"spec": self.spec, "kind": "match", "feature": self.feature.label,
                "target": self.target, "target_source": self.target_source}


@dataclass(frozen=True, eq=False)
class SubjectObjective(Objective):
    """Match a human trial (or a group's mean) in z over the four model features:
    g = −‖z − target‖₂ (0 at the target; one unit = one human standard deviation).

    Attributes:
        target: (4,) target z-scores of Amplitude, Consistency, Smoothness, Energy.
        target_source: Subject id, or ``surgeons`` / ``trainees``.
    """

    target: np.ndarray
    target_source: str

    @property
    def spec(self) -> str:
        return f"match:{self.target_source}"

    def distance(self, features: FeatureValues) -> float:
        """d, the Euclidean distance in z over MODEL_FEATURES [human std]."""
        z = np.array([float(features.z[name]) for name in MODEL_FEATURES])
        return float(np.sqrt(np.sum((z - self.target) ** 2)))

    def score(self, features: FeatureValues) -> float:
        return -self.distance(features)

    def describe(self) -> dict[str, Any]:
        return {"spec": self.spec, "kind": "match_subject",
                "features": [name + Z_SUFFIX for name in MODEL_FEATURES],
                "target": [float(v) for v in self.target], "target_source": self.target_source}


def subject_objective(who: str, reference: ReferenceLike | None = None) -> SubjectObjective:
    """The ``match:SUBJECT`` objective of a subject id or ``surgeons`` / ``trainees``.

    Raises:
        InputError: Unknown subject, listing the valid ones.
    """
    ref = reference if reference is not None else _load_reference()
    z = np.stack([np.asarray(ref.z[name], dtype=np.float64) for name in MODEL_FEATURES],
                 axis=-1)  # (18, 4)
    subjects = [str(s) for s in np.asarray(ref.subjects)]
    key = who.strip()
    if key.lower() in GROUP_TARGETS:
        surgeon = np.asarray(ref.is_surgeon, dtype=bool)
        mask = surgeon if key.lower() == "surgeons" else ~surgeon
        return SubjectObjective(z[mask].mean(axis=0), key.lower())
    for index, subject in enumerate(subjects):
        if subject.lower() == key.lower():
            return SubjectObjective(z[index].copy(), subject)
    raise InputError(f"unknown subject '{who}' (valid: {', '.join(subjects)}, "
                     f"{', '.join(GROUP_TARGETS)})")


@dataclass(frozen=True, eq=False)
class ExpertObjective(Objective):
    """1-NN regression of one expert's score on z-scored (Amplitude, Consistency).

    Attributes:
        expert: Expert name (A..D).
        points: (15, 2) z-scored (Amplitude, Consistency) of the scored human trials.
        scores: (15,) that expert's scores (0..3).
        subjects: (15,) subject ids of those trials.
    """

    expert: str
    points: np.ndarray
    scores: np.ndarray
    subjects: tuple[str, ...]

    @property
    def spec(self) -> str:
        return f"expert:{self.expert}"

    def predict(self, amplitude_z: np.ndarray | float,
                consistency_z: np.ndarray | float) -> np.ndarray:
        """Nearest-neighbour score at z-scored (Amplitude, Consistency) points.

        Args:
            amplitude_z: Query z(Amplitude), any shape.
            consistency_z: Query z(Consistency), same shape.

        Returns:
            Scores, same shape as the queries.
        """
        a = np.asarray(amplitude_z, dtype=np.float64)
        c = np.asarray(consistency_z, dtype=np.float64)
        query = np.stack([a.ravel(), c.ravel()], axis=-1)  # (Q, 2)
        d2 = ((query[:, None, :] - self.points[None, :, :]) ** 2).sum(axis=-1)  # (Q, 15)
        nearest = np.argmin(d2, axis=1)  # first index on ties
        return self.scores[nearest].astype(np.float64).reshape(a.shape)

    def nearest_subject(self, features: FeatureValues) -> str:
        """Subject id of the nearest scored human trial."""
        q = np.array([features.z[EXPERT_FEATURES[0]], features.z[EXPERT_FEATURES[1]]])
        return self.subjects[int(np.argmin(((self.points - q) ** 2).sum(axis=1)))]

    def score(self, features: FeatureValues) -> float:
        return float(self.predict(features.z[EXPERT_FEATURES[0]],
                                  features.z[EXPERT_FEATURES[1]]))

    def describe(self) -> dict[str, Any]:
        return {"spec": self.spec, "kind": "expert", "expert": self.expert,
                "features": [name + Z_SUFFIX for name in EXPERT_FEATURES],
                "points": self.points.tolist(), "scores": self.scores.tolist(),
                "subjects": list(self.subjects)}


def parse_feature(token: str) -> FeatureKey:
    """Parse ``Smoothness`` / ``smoothness_z`` into a :class:`FeatureKey`.

    Raises:
        InputError: Unknown feature, listing the valid ones.
    """
    text = token.strip()
    zscored = text.lower().endswith(Z_SUFFIX)
    base = text[: -len(Z_SUFFIX)] if zscored else text
    for name in FEATURE_NAMES:
        if base.lower() == name.lower():
            return FeatureKey(name, zscored)
    raise InputError(f"unknown feature '{token}' (valid: {', '.join(FEATURE_NAMES)}, "
                     f"optionally with a '{Z_SUFFIX}' suffix for the z-score)")


def parse_objective(name: str, target: float | None = None,
                    reference: ReferenceLike | None = None) -> Objective:
    """Parse an objective NAME (see the module docstring) into an :class:`Objective`.

    Args:
        name: e.g. ``Smoothness``, ``min:Energy``, ``match:Consistency:SA``,
            ``match:Amplitude=0.4``, ``expert:A``.
        target: Target value for ``match:FEATURE`` without a target in the name.
        reference: Human reference; loaded with ``human_reference()`` only if
            the objective needs it and none is given.

    Raises:
        InputError: Unknown form, feature, subject or expert (listing valid ones),
            a missing or doubly given match target.
    """
    text = name.strip()
    head, sep, rest = text.partition(":")
    kind = head.lower() if sep else ""
    if not sep:
        if target is not None:
            raise InputError("--target only goes with a match:FEATURE objective")
        return FeatureObjective(parse_feature(text), +1.0)
    if kind in ("max", "min"):
        if target is not None:
            raise InputError("--target only goes with a match:FEATURE objective")
        return FeatureObjective(parse_feature(rest), +1.0 if kind == "max" else -1.0)
    if kind == "match":
        return _parse_match(rest, target, reference)
    if kind == "expert":
        if target is not None:
            raise InputError("--target only goes with a match:FEATURE objective")
        return expert_objective(rest.strip(), reference)
    raise InputError(f"unknown objective '{name}' (valid forms: {', '.join(VALID_FORMS)}; "
                     f"FEATURE: {', '.join(FEATURE_NAMES)})")


def _parse_match(rest: str, target: float | None,
                 reference: ReferenceLike | None) -> MatchObjective | SubjectObjective:
    head = rest.partition(":")[0].partition("=")[0].strip()
    is_feature = any(head.lower() in (n.lower(), (n + Z_SUFFIX).lower()) for n in FEATURE_NAMES)
    if not is_feature and ":" not in rest and "=" not in rest:
        if target is not None:
            raise InputError("--target does not go with a match:SUBJECT objective")
        return subject_objective(rest, reference)
    if "=" in rest:
        feature_token, _, value_text = rest.partition("=")
        if target is not None:
            raise InputError("match target given twice (in the name and with --target)")
        try:
            value = float(value_text)
        except ValueError:
            raise InputError(f"match target '{value_text}' is not a number") from None
        if not np.isfinite(value):
            raise InputError(f"match target '{value_text}' is not finite")
        return MatchObjective(parse_feature(feature_token), value, "value")
    feature_token, sep, who = rest.partition(":")
    feature = parse_feature(feature_token)
    if not sep:
        if target is None:
            raise InputError(f"match:{feature.label} needs a target: "
                             f"match:{feature.label}:SUBJECT, match:{feature.label}=VALUE "
                             "or --target VALUE")
        if not np.isfinite(target):
            raise InputError(f"--target {target} is not finite")
        return MatchObjective(feature, float(target), "value")
    if target is not None:
        raise InputError("match target given twice (a subject and --target)")
    ref = reference if reference is not None else _load_reference()
    values = feature.reference_values(ref)
    subjects = [str(s) for s in np.asarray(ref.subjects)]
    who_clean = who.strip()
    surgeon = np.asarray(ref.is_surgeon, dtype=bool)
    if who_clean.lower() in GROUP_TARGETS:
        mask = surgeon if who_clean.lower() == "surgeons" else ~surgeon
        return MatchObjective(feature, float(np.mean(values[mask])), who_clean.lower())
    for index, subject in enumerate(subjects):
        if subject.lower() == who_clean.lower():
            return MatchObjective(feature, float(values[index]), subject)
    raise InputError(f"unknown subject '{who}' (valid: {', '.join(subjects)}, "
                     f"{', '.join(GROUP_TARGETS)})")


def expert_objective(expert: str, reference: ReferenceLike | None = None) -> ExpertObjective:
    """The 1-NN expert-score objective of one expert (A..D).

    Raises:
        InputError: Unknown expert, listing the valid ones.
    """
    ref = reference if reference is not None else _load_reference()
    names = [str(n) for n in np.asarray(ref.expert_names)]
    matches = [i for i, n in enumerate(names) if n.lower() == expert.lower()]
    if not matches:
        raise InputError(f"unknown expert '{expert}' (valid: {', '.join(names)})")
    row = matches[0]
    scores = np.asarray(ref.expert_scores, dtype=np.float64)[row]
    count = scores.shape[0]
    points = np.stack([np.asarray(ref.z[f], dtype=np.float64)[:count]
                       for f in EXPERT_FEATURES], axis=-1)
    subjects = tuple(str(s) for s in np.asarray(ref.subjects)[:count])
    return ExpertObjective(names[row], points, scores, subjects)


def _load_reference() -> ReferenceLike:
    """The human reference (imported here: the force model is heavy to import)."""
    from cutctl.forces.reference import human_reference

    return human_reference()
