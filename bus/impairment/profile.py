"""Impairment profiles: models and their parameters, applied in order (read from TOML files by
:mod:`bus.impairment.profile_files`; a Robotarium package carries its profile as JSON).

    name = "paper"
    description = "..."
    max_age_ticks = 10           # how old (world ticks) a message may be and still be used; default: the largest delay
    [[model]]
    kind = "bernoulli_loss"      # a key of MODELS
    probability = 0.1

A malformed profile raises ConfigError naming the source and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bus.impairment.model import ImpairmentModel
from bus.impairment.models.bernoulli_loss import BernoulliLoss
from bus.impairment.models.delay import TickDelay
from bus.impairment.models.distance_loss import DistanceLoss
from bus.impairment.models.gaussian_disturbance import GaussianDisturbance
from bus.impairment.models.gilbert_elliott import GilbertElliottLoss
from bus.impairment.models.latency import Latency
from configuration import ConfigError, from_mapping, to_mapping

MODELS: dict[str, type] = {
    "bernoulli_loss": BernoulliLoss,
    "gilbert_elliott": GilbertElliottLoss,
    "distance_loss": DistanceLoss,
    "delay": TickDelay,
    "gaussian_disturbance": GaussianDisturbance,
    "latency": Latency,
}
MAX_AGE_LIMIT_TICKS = 10_000


@dataclass(frozen=True)
class ImpairmentProfile:
    name: str
    description: str
    models: tuple[tuple[str, ImpairmentModel], ...]
    max_age_ticks: int | None = None
    """"Fresh enough": a receiver uses a message at most this many world ticks old; None: ``max_delay_ticks``."""

    @property
    def max_delay_ticks(self) -> int:
        return max((model.max_delay_ticks for _, model in self.models), default=0)

    @property
    def freshness_ticks(self) -> int:
        """The age in ticks up to which an arrived message is used (``max_age_ticks`` or the largest delay)."""
        return self.max_delay_ticks if self.max_age_ticks is None else self.max_age_ticks

    def as_dict(self) -> dict:
        extra = {} if self.max_age_ticks is None else {"max_age_ticks": self.max_age_ticks}
        return {"name": self.name, "description": self.description, **extra,
                "model": [{"kind": kind, **to_mapping(model)} for kind, model in self.models]}


def profile_from_mapping(data: dict, source: str) -> ImpairmentProfile:
    unknown = sorted(set(data) - {"name", "description", "max_age_ticks", "model"})
    if unknown:
        raise ConfigError(f"{source}: {unknown[0]}: unknown key (allowed keys: description, max_age_ticks, model, name)")
    max_age = data.get("max_age_ticks")
    if max_age is not None and (not isinstance(max_age, int) or isinstance(max_age, bool)
                                or not 0 <= max_age <= MAX_AGE_LIMIT_TICKS):
        raise ConfigError(f"{source}: max_age_ticks: {max_age!r} is not a whole number of ticks in [0, {MAX_AGE_LIMIT_TICKS}]")
    models = []
    for index, table in enumerate(data.get("model", [])):
        key = f"{source}: model[{index}]"
        if not isinstance(table, dict) or "kind" not in table:
            raise ConfigError(f"{key}.kind: every [[model]] needs a kind, one of {', '.join(sorted(MODELS))}")
        kind = table["kind"]
        if kind not in MODELS:
            raise ConfigError(f"{key}.kind: {kind!r} is not one of {', '.join(sorted(MODELS))}")
        parameters = {k: v for k, v in table.items() if k != "kind"}
        models.append((kind, from_mapping(MODELS[kind], parameters, prefix=f"{key}.")))
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ConfigError(f"{source}: name: expected a string, got {name!r}")
    return ImpairmentProfile(name=name, description=str(data.get("description", "")), models=tuple(models),
                             max_age_ticks=max_age)
