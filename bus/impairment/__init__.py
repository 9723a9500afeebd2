"""The network impairment layer: per directed link, deterministic, models as plug-ins, profiles as TOML.

See :mod:`bus.impairment.layer` for the decision pipeline and :mod:`bus.impairment.profile_files` for the
profile files; models live one per file in ``bus/impairment/models`` and are registered in
``MODELS`` by the name profiles use.
"""

from bus.impairment.layer import ImpairmentLayer, LinkDecision, ArrivalBuffer, link_report
from bus.impairment.profile import MODELS, ImpairmentProfile
from bus.impairment.profile_files import load_profile

__all__ = ["MODELS", "ArrivalBuffer", "ImpairmentLayer", "ImpairmentProfile", "LinkDecision", "link_report", "load_profile"]
