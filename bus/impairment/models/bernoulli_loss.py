"""Independent loss with a fixed probability, of a message or of a link for a whole policy step.

``scope`` is how the loss is read:

- ``"message"``: every message of every round is lost on its own (a network dropping packets);
- ``"link_step"``: the paper's reading (Sec. VI, "a link is removed from the graph with probability
  0.1"): one draw per link and policy step, shared by all three rounds, so a lost link is absent
  from robot i's neighbourhood for the whole step, never present in round 1 and gone in round 3.

``undirected`` (used with ``link_step``): the draw belongs to the pair {i, j}, so i -> j and j -> i
are lost together. That is the paper's graph: N^i comes from r_comm and is symmetric, and the port
terms of a pair (Eqs. Restimate, Jestimate: [R]_ij from Z^R_ij and Z^R_ji, J_ij = Z^J_ij - (Z^J_ji)^T)
need both ends' messages, so a link missing in one direction only would give i and j different
views of the same pair. ``undirected = false`` draws per directed link (the authors' deployment
script decides per directed link).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bus.impairment.model import Draws, Link, LinkEffect
from configuration import bounds, choices


@dataclass(frozen=True)
class BernoulliLoss:
    probability: float = field(default=0.1, metadata=bounds(0.0, 1.0))
    scope: str = field(default="message", metadata=choices("message", "link_step"))
    undirected: bool = True
    """Only with scope "link_step": one draw for both directions of a pair."""
    max_delay_ticks = 0

    def decide(self, link: Link, draws: Draws) -> LinkEffect:
        u = draws()[0] if self.scope == "message" else draws.link_step(undirected=self.undirected)
        lost = bool(u < self.probability)
        return LinkEffect(dropped=lost, reasons=["loss"] if lost else [])
