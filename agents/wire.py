"""The policy's round messages as bus payloads (float64 vectors) and back.

Round 1: x^j (6 + n_extra). Round 2: [dH^j/dx^i (4), Z^R_ji (4), Z^J_ji (16, row-major)] = 24 floats.
Round 3: dH/dx^j (4). A payload of the wrong size unpacks to None (a dropped message).
"""

from __future__ import annotations

import numpy as np

from controllers.numpy_runtime import PHYSICAL_DIM, Round2Message

ROUND2_SIZE = 2 * PHYSICAL_DIM + PHYSICAL_DIM**2


def pack_round2(message: Round2Message) -> np.ndarray:
    return np.concatenate([np.ravel(message.dH_dx), np.ravel(message.z_r), np.ravel(message.z_j)]).astype(np.float64)


def unpack_round2(payload: np.ndarray) -> Round2Message | None:
    payload = np.asarray(payload, dtype=np.float64)
    if payload.shape != (ROUND2_SIZE,):
        return None
    return Round2Message(dH_dx=payload[:PHYSICAL_DIM], z_r=payload[PHYSICAL_DIM:2 * PHYSICAL_DIM],
                         z_j=payload[2 * PHYSICAL_DIM:].reshape(PHYSICAL_DIM, PHYSICAL_DIM))
