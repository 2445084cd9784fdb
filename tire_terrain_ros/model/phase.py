"""Phase codes of a spoke: free, stick, or slipping forward, backward or along the axle."""
from __future__ import annotations

from enum import IntEnum


class Phase(IntEnum):
    """Spoke phase codes (also the wire codes of the node's phase topic)."""

    FREE = 0
    STICK = 1
    FORWARD_SLIP = 2  # the anchor slides with a component toward +x
    BACKWARD_SLIP = 3  # ... toward -x
    LATERAL_SLIP = 4  # slides along the axle only (no x component beyond 1e-12 R)
