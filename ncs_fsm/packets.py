"""Packet values exchanged between blocks: a record (value, stamp, seq, valid).

``stamp`` is the time (s) the packet was made, ``seq`` its sequence number, ``valid`` whether the
slot holds a packet at all. A :class:`PacketFrame` is an array of packets (struct of arrays).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Packet(NamedTuple):
    value: float = 0.0
    stamp: float = 0.0
    seq: int = 0
    valid: bool = False


EMPTY = Packet()


class PacketFrame(NamedTuple):
    value: np.ndarray
    stamp: np.ndarray
    seq: np.ndarray
    valid: np.ndarray

    @staticmethod
    def empty(n: int) -> PacketFrame:
        return PacketFrame(np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64),
                           np.zeros(n, dtype=bool))

    def packets(self) -> list[Packet]:
        """The valid packets, in slot order."""
        return [Packet(float(self.value[i]), float(self.stamp[i]), int(self.seq[i]), True)
                for i in np.flatnonzero(self.valid)]
