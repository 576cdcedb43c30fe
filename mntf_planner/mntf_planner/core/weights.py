"""The planner's store of subnetwork weights received over DDS (paper Sec. IV.D: the planner
plans on every network's best weights so far while they learn).

The trainer names each version of a network's weights by the SHA-256 of its checkpoint bytes
(``subnetwork_status``) and serves the bytes (``get_weights``). Anyone on the DDS domain can do
either, so an answer is kept only when it is for the subnetwork asked for, no larger than any
checkpoint, and its bytes have the digest it states; it is written (temporary name, fsync,
rename) under a name made from the integer subnetwork id, never one from a message. What the
bytes hold is checked when they are loaded (``mntf_fields.core.checkpoint``: safetensors only,
config, finite weights). A digest refused once is not fetched again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mntf_common.core.files import atomic_write_bytes
from mntf_fields.core.checkpoint import MAX_BYTES, SUFFIX, digest
from mntf_planner.errors import WeightsRefused


@dataclass(frozen=True)
class Received:
    sha256: str  # hex digest of the checkpoint bytes
    path: Path  # the file in the store


@dataclass
class WeightStore:
    root: Path  # directory the received checkpoints are written to
    received: dict[int, Received] = field(default_factory=dict)
    refused: dict[int, str] = field(default_factory=dict)  # net -> digest not fetched again

    def wanted(self, nid: int, sha256: str) -> bool:
        """Whether the weights ``sha256`` of subnetwork ``nid`` are neither held nor refused."""
        held = self.received.get(nid)
        return bool(sha256) and (held is None or held.sha256 != sha256) and self.refused.get(nid) != sha256

    def accept(self, nid: int, named: str, answered_id: int, sha256: str, data: bytes) -> Received:
        """Keep the answer to a request for ``nid`` whose status named digest ``named``.

        The answer may be a newer version than ``named`` (the trainer moved on meanwhile): it
        is kept under its own digest. WeightsRefused (and ``named`` refused) otherwise."""
        problem = ""
        if answered_id != nid:
            problem = f"the answer holds subnetwork {answered_id}'s weights"
        elif len(data) > MAX_BYTES:
            problem = f"{len(data)} bytes, more than any field checkpoint ({MAX_BYTES})"
        elif not data:
            problem = "no bytes"
        elif digest(data) != sha256:
            problem = f"the bytes do not have the SHA-256 the answer states ({sha256[:12]}...)"
        if problem:
            self.refused[nid] = named
            raise WeightsRefused(f"subnetwork {nid}: {problem}")
        path = atomic_write_bytes(self.root / f"subnetwork_{int(nid):03d}{SUFFIX}", data)
        got = Received(sha256, path)
        self.received[nid] = got
        self.refused.pop(nid, None)
        return got

    def drop(self, nid: int) -> None:
        """Forget ``nid``'s weights as unusable (their digest is not fetched again)."""
        held = self.received.pop(nid, None)
        if held is not None:
            self.refused[nid] = held.sha256
