"""Reading a run's MCAP recording back: raw samples, and the run's messages as arrays.

Works on complete files and on files whose recorder was killed: the reader goes through the file
linearly without its index (which a killed recorder never wrote) and keeps every complete chunk.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from mcap.reader import NonSeekingReader

from bus import codec
from bus.record_admission import RecordAdmission
from bus.recorder import RAW_ENCODING


@dataclass
class Recording:
    samples: list[tuple[int, str, bytes]] = field(default_factory=list)
    """(log time ns, key, bytes) of every recorded bus sample, in file order."""
    decoded_messages: int = 0
    """Messages of the decoded and scene channels (everything not raw)."""
    truncated: bool = False
    """The file ended inside a record (its recorder was killed)."""
    reader_error: str = ""
    """Why the reader stopped before the file's end, as the mcap reader said it ("" for a whole file)."""

    def messages(self, expected_run: int | None = None) -> list[tuple[str, codec.Message]]:
        """Decoded samples, skipping what does not decode (foreign or malformed)."""
        decoded = []
        for _, key, payload in self.samples:
            try:
                decoded.append((key, codec.decode(payload, expected_run=expected_run)))
            except codec.CodecError:
                continue
        return decoded

    def ticks(self, expected_run: int | None = None) -> dict[str, np.ndarray]:
        """World ticks as arrays: tick (T,), time_s (T,), poses (T, n, 3), goals (T, n, 2), alive (T, n).

        One per tick index (the first), of the team size most ticks have: a tick of another size (which no
        receiver of the run admits) is left out, so the arrays stay rectangular."""
        ticks, seen = [], set()
        for _, message in self.messages(expected_run):
            if isinstance(message, codec.WorldTick) and message.tick not in seen:
                seen.add(message.tick)
                ticks.append(message)
        if ticks:
            sizes = [len(t.poses) for t in ticks]
            team = max(set(sizes), key=sizes.count)
            ticks = [t for t in ticks if len(t.poses) == team]
        return {"tick": np.array([t.tick for t in ticks]), "time_s": np.array([t.time_s for t in ticks]),
                "poses": np.array([t.poses for t in ticks]), "goals": np.array([t.goals for t in ticks]),
                "alive": np.array([t.alive for t in ticks])}

    def admitted(self, run: str, robots: int | None) -> tuple["Recording", dict[str, int]]:
        """The samples a live receiver of ``run`` would have admitted, in file order (bus/record_admission.py, as the
        recorder judges them), and the count of the others by reason: what replay computes from."""
        gate = RecordAdmission(run, robots, tick_s=None)
        kept = [sample for sample in self.samples if gate.judge(sample[1], sample[2]).message is not None]
        return replace(self, samples=kept), dict(gate.refused)

    def link_decisions(self, expected_run: int | None = None) -> np.ndarray:
        """Every reported link decision, with its tick: fields tick, sender, receiver, round, fate, delay, age."""
        rows = []
        for _, message in self.messages(expected_run):
            if isinstance(message, codec.LinkReport):
                for d in message.decisions:
                    rows.append((message.tick, *(d[name] for name in codec.LINK_DECISION.names)))
        return np.array(rows, dtype=[("tick", "<u4"), *((name, codec.LINK_DECISION[name]) for name in codec.LINK_DECISION.names)])


def read_recording(path: str | Path) -> Recording:
    recording = Recording()
    with open(path, "rb") as stream:
        try:
            for _, channel, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                if channel.message_encoding == RAW_ENCODING:
                    recording.samples.append((message.log_time, channel.topic, message.data))
                else:
                    recording.decoded_messages += 1
        except Exception as error:  # the mcap reader's own errors for a file cut inside a record  # noqa: BLE001
            recording.truncated = True
            recording.reader_error = f"{type(error).__name__}: {error}"
    return recording
