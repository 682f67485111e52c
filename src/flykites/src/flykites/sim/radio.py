"""The embedded radio: delivers packets only between linked agents (Def. 1).

A packet sent at step k reaches its receiver at step k+1 if the link model
links both at that moment; otherwise it is lost (no retransmission here: the
agents' protocols tolerate loss).  Optional faults drop packets at random or
make links flicker near the range limit, from a seeded generator.
"""

from typing import Dict, Iterable, List, Set, Tuple

import numpy as np

from ..agents.interface import Packet
from ..comm import LinkModel

Point = Tuple[float, float]
Pair = Tuple[str, str]


class Radio:
    def __init__(self, model: LinkModel, rng: np.random.Generator,
                 loss_p: float = 0.0, flicker_p: float = 0.0) -> None:
        self.model = model
        self.rng = rng
        self.loss_p = loss_p
        self.flicker_p = flicker_p
        self.sent = 0
        self.delivered = 0
        self.lost = 0

    def update_links(self, positions: Dict[str, Point]) -> Set[Pair]:
        """The set of linked (sorted) name pairs at these true positions."""
        pairs = set(self.model.linked_pairs(positions))
        if self.flicker_p > 0.0 and pairs:
            pairs = {p for p in sorted(pairs) if not self._flickers(p, positions)}
        return pairs

    def _flickers(self, pair: Pair, positions: Dict[str, Point]) -> bool:
        # Links near the range limit drop out now and then (a fading channel).
        a, b = positions[pair[0]], positions[pair[1]]
        rng_m = getattr(self.model, "range_m", None)
        if rng_m is None:
            return False
        d = float(np.hypot(a[0] - b[0], a[1] - b[1]))
        return d > 0.8 * rng_m and self.rng.random() < self.flicker_p

    @staticmethod
    def neighbours(links: Iterable[Pair]) -> Dict[str, Set[str]]:
        out: Dict[str, Set[str]] = {}
        for a, b in links:
            out.setdefault(a, set()).add(b)
            out.setdefault(b, set()).add(a)
        return out

    def deliver(self, outboxes: Dict[str, List[Packet]], links: Set[Pair]) -> Dict[str, List[Packet]]:
        """Route each sender's packets to linked receivers; returns inboxes."""
        nbrs = self.neighbours(links)
        inboxes: Dict[str, List[Packet]] = {}
        for src in sorted(outboxes):
            for packet in outboxes[src]:
                receivers = sorted(nbrs.get(src, ())) if packet.dst is None else [packet.dst]
                for dst in receivers:
                    self.sent += 1
                    if dst not in nbrs.get(src, ()):
                        self.lost += 1
                        continue
                    if self.loss_p > 0.0 and self.rng.random() < self.loss_p:
                        self.lost += 1
                        continue
                    self.delivered += 1
                    inboxes.setdefault(dst, []).append(packet)
        return inboxes
