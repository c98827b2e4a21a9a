"""News beliefs: what a UAV observed since it last shared, and its map (docs/method.md §5).

Each UAV keeps a news belief ``B̂`` updated like its own belief but only with its
observations since it last shared. It is kept as the UAV's observation log with one
cursor per receiver (BM) or one for all (BS), so its cost is the area the news covers:
a news map (:class:`NewsBelief`) is built only at an exchange (:func:`build_news`),
over the bounding box of the observations it carries.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autonomy.boxes import bounding_box
from autonomy.mapping import MappingConfig, mapper_class
from autonomy.sensor import Observation, SensorModel

__all__ = ["NewsBelief", "NewsLog", "build_news"]


@dataclass(frozen=True, eq=False)
class NewsBelief:
    """A news belief over the bounding box of the observations it carries.

    Attributes
    ----------
    rows, cols : slice
        Bounding box in the field raster.
    belief : ndarray, shape (box rows, box cols)
        ``B̂``: 0.5 at cells it does not carry.
    carried : ndarray of bool, same shape
        Cells some observation of the news saw.
    sender : int
        UAV id of the sender.
    sender_altitude_m : float
        The sender's altitude when it sent (confidence-weighted fusion).
    """

    rows: slice
    cols: slice
    belief: np.ndarray
    carried: np.ndarray
    sender: int
    sender_altitude_m: float


class NewsLog:
    """A UAV's own observations since it last shared, per receiver.

    With ``per_receiver=False`` (BS) one cursor serves every receiver: sending to
    anyone resets the news for all. With ``per_receiver=True`` (BM) each receiver has
    its own cursor: sending to ``j`` resets only the news for ``j``. The log keeps
    each observation once, whatever the number of receivers, and forgets it once
    every receiver has had it.
    """

    def __init__(self, per_receiver: bool) -> None:
        self.per_receiver = per_receiver
        self._entries: list[Observation] = []
        self._offset = 0  # absolute index of _entries[0]
        self._cursors: dict[int, int] = {}
        self._shared_cursor = 0

    def append(self, observation: Observation) -> None:
        self._entries.append(observation)

    def _cursor(self, receiver: int) -> int:
        if not self.per_receiver:
            return self._shared_cursor
        return self._cursors.get(receiver, 0)

    def pending(self, receiver: int) -> list[Observation]:
        """Observations ``receiver`` has not had from this UAV yet, oldest first."""
        start = max(self._cursor(receiver) - self._offset, 0)
        return self._entries[start:]

    def mark_sent(self, receiver: int) -> None:
        """BM: everything logged so far has reached ``receiver``."""
        if not self.per_receiver:
            raise ValueError("a BS news log is reset for all receivers: use mark_sent_to_all")
        self._cursors[receiver] = self._offset + len(self._entries)

    def mark_sent_to_all(self) -> None:
        """BS: the news has been sent; it starts again from nothing."""
        if self.per_receiver:
            raise ValueError("a BM news log is reset per receiver: use mark_sent")
        self._shared_cursor = self._offset + len(self._entries)
        self._entries.clear()
        self._offset = self._shared_cursor

    def prune_for(self, receivers: list[int]) -> None:
        """BM: forget what every one of ``receivers`` has had (one never met keeps
        everything: the whole log is its news)."""
        if not self.per_receiver or not receivers:
            return
        low = min(self._cursors.get(r, 0) for r in receivers)
        drop = low - self._offset
        if drop > 0:
            del self._entries[:drop]
            self._offset += drop

    def __len__(self) -> int:
        return len(self._entries)


def build_news(
    observations: Sequence[Observation],
    *,
    sensor: SensorModel,
    config: MappingConfig,
    sender: int,
    sender_altitude_m: float,
) -> NewsBelief | None:
    """The news belief of some observations: what the sender's mapping mode makes of
    them from a map of 0.5 (its ``news_map``), over their bounding box. None when
    there is nothing to send."""
    obs = [o for o in observations if o.z.size]
    if not obs:
        return None
    box = bounding_box((o.rows, o.cols) for o in obs)
    belief, carried = mapper_class(config).news_map(obs, box, sensor=sensor, config=config)
    return NewsBelief(*box, belief, carried, sender, sender_altitude_m)
