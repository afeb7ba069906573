"""MAVLink 2 signing settings of one link, and how to read a signing key file (no I/O besides that).

Kept apart from :mod:`.link` (which re-exports :class:`SigningConfig`) so that the link module stays
about connections and messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class SigningConfig:
    """MAVLink 2 signing for one link.

    ``key`` is the 32-byte secret; every outgoing message is signed, and incoming unsigned (or
    badly signed) messages are refused unless ``allow_unsigned`` is set. ``link_id`` tells the
    streams of one key apart (one per physical link). ``initial_timestamp`` is in 10 us units since
    2015-01-01 (None: now).
    """

    key: bytes
    allow_unsigned: bool = False
    link_id: int = 0
    initial_timestamp: int | None = None

    def __post_init__(self) -> None:
        if len(self.key) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"signing link_id must be in 0..255, got {self.link_id}")

    @classmethod
    def from_key_file(cls, path: str | Path, **kwargs: Any) -> SigningConfig:
        """Read a key file: 32 raw bytes, or 64 hexadecimal digits (whitespace ignored)."""
        data = Path(path).read_bytes()
        if len(data) == 32:
            return cls(key=data, **kwargs)
        text = data.decode("ascii", errors="replace").strip()
        try:
            key = bytes.fromhex(text)
        except ValueError:
            key = b""
        if len(key) != 32:
            raise ValueError(
                f"{path}: expected 32 raw bytes or 64 hexadecimal digits, got {len(data)} bytes"
            )
        return cls(key=key, **kwargs)


@dataclass(frozen=True)
class SignatureRefusals:
    """Messages from one source that this link's signing refused, by why."""

    sysid: int
    compid: int
    wrong_signature: int = 0  # signed, but not with our key (or an old timestamp)
    unsigned: int = 0  # not signed at all, while we require signatures

    def plus(self, *, signed: bool) -> SignatureRefusals:
        """These counts with one more refused message (signed with another key, or unsigned)."""
        return SignatureRefusals(
            self.sysid, self.compid, self.wrong_signature + signed, self.unsigned + (not signed)
        )


def refused_frame(msg: Any) -> tuple[int, int, bool] | None:
    """(sysid, compid, signed) of a BAD_DATA that pymavlink refused as "Invalid signature", from
    its MAVLink 2 header (0xFD, len, incompat flags with bit 0 = signed, compat, seq, sysid,
    compid); None for anything else."""
    data = bytes(getattr(msg, "data", b""))
    if getattr(msg, "reason", "") != "Invalid signature" or len(data) < 7 or data[0] != 0xFD:
        return None
    return data[5], data[6], bool(data[2] & 0x01)  # MAVLINK_IFLAG_SIGNED


def allow_all_unsigned(_mav: Any, _msg_id: int) -> bool:
    """pymavlink's allow_unsigned_callback for ``allow_unsigned``: accept every unsigned frame."""
    return True
