"""FMU state of the pythonfmu slaves of :mod:`conforming_slave`: the snapshot
(:class:`FmuState`) and its serialized form (standard library only).

A serialized state is a tagged, checksummed pickle (:func:`state_to_bytes`): a header
line naming the format, the model and the payload's SHA-256, then the payload; a
foreign, corrupt or other model's blob is refused with a message
(:func:`state_from_bytes`) instead of being mis-restored. The live slave inside a
snapshot is written as a reference (:data:`SLAVE`), so that restoring binds it to the
instance that restores. Like any pickle, a serialized state is trusted data: the tag
and checksum catch mistakes, not malice.

This module is embedded in every FMU beside ``conforming_slave`` under the top-level
name ``conforming_slave_state``.
"""

from __future__ import annotations

import hashlib
import io
import pickle
from typing import Any

#: First bytes of a serialized FMU state; the format version follows on the same line.
STATE_MAGIC = b"arm2-cosim FMU state v"
#: Version of the serialized state layout (bump when :class:`FmuState` changes).
STATE_VERSION = 1
#: pickle protocol of serialized states (fixed, so the bytes do not depend on Python).
STATE_PICKLE_PROTOCOL = 4


class FmuStateError(ValueError):
    """An FMU state that cannot be taken, serialized or restored."""


class _SlaveReference:
    """Stands for the slave itself inside a snapshot (an attribute may refer to it)."""

    def __repr__(self) -> str:
        return "<the slave>"


_SLAVE = _SlaveReference()


class FmuState:
    """One snapshot of a slave: what ``fmi2GetFMUstate`` hands to the importer.

    Attributes
    ----------
    identity : tuple of str
        (model class name, GUID of the FMU or ``""`` outside an FMU, interface digest):
        a state is restored only into an instance of the same identity.
    attributes : dict
        Deep copy of the slave's state attributes; references to the slave itself are
        replaced by a placeholder.
    """

    __slots__ = ("identity", "attributes")

    def __init__(self, identity: tuple[str, str, str], attributes: dict[str, Any]) -> None:
        self.identity = identity
        self.attributes = attributes


def state_to_bytes(state: FmuState) -> bytes:
    """Serialize ``state`` into a tagged, checksummed blob.

    Layout: ``STATE_MAGIC + version``, the model name and the SHA-256 (hex) of the
    payload, one per line, then the payload: ``state`` pickled with protocol
    :data:`STATE_PICKLE_PROTOCOL`.

    Raises
    ------
    FmuStateError
        If ``state`` is not an :class:`FmuState` or an attribute cannot be pickled
        (the message names it).
    """
    if not isinstance(state, FmuState):
        raise FmuStateError(f"not an arm2 FMU state: {type(state).__name__}")
    try:
        payload = _pickle(state)
    except Exception:
        for name, value in state.attributes.items():
            try:
                _pickle(value)
            except Exception as err:
                raise FmuStateError(f"FMU state of {state.identity[0]} cannot be serialized: "
                                    f"attribute {name!r} ({type(value).__name__}): "
                                    f"{err}") from None
        raise
    digest = hashlib.sha256(payload).hexdigest()
    header = f"{STATE_VERSION}\n{state.identity[0]}\n{digest}\n".encode()
    return STATE_MAGIC + header + payload


def state_from_bytes(data: bytes, model: str | None = None) -> FmuState:
    """Inverse of :func:`state_to_bytes`; refuses anything it did not write.

    Parameters
    ----------
    data : bytes
        A blob written by :func:`state_to_bytes`.
    model : str, optional
        The model that reads it: a blob of another model is refused before its
        payload is unpickled.

    Raises
    ------
    FmuStateError
        For a blob without the tag, of another format version or model, whose
        checksum does not match (truncated or corrupt), or that does not hold an
        :class:`FmuState`.
    """
    data = bytes(data)
    what = "serialized FMU state rejected"
    if not data.startswith(STATE_MAGIC):
        raise FmuStateError(f"{what}: {len(data)} bytes that are not an arm2-cosim FMU "
                            "state (foreign data)")
    version, _, rest = data[len(STATE_MAGIC):].partition(b"\n")
    if version != str(STATE_VERSION).encode():
        raise FmuStateError(f"{what}: format version {version.decode('ascii', 'replace')!r}"
                            f", this FMU reads version {STATE_VERSION}")
    owner, _, rest = rest.partition(b"\n")
    owner_name = owner.decode("ascii", "replace")
    if model is not None and owner_name != model:
        raise FmuStateError(f"{what}: it is a state of {owner_name}, not of {model}")
    digest, _, payload = rest.partition(b"\n")
    if hashlib.sha256(payload).hexdigest().encode() != digest:
        raise FmuStateError(f"{what}: checksum mismatch (truncated or corrupt)")
    try:
        state = _StateUnpickler(io.BytesIO(payload)).load()
    except Exception as err:
        raise FmuStateError(f"{what}: cannot read its payload: {err}") from None
    if not isinstance(state, FmuState) or state.identity[0] != owner_name:
        raise FmuStateError(f"{what}: it does not hold an FMU state of {owner_name}")
    return state


def _pickle(value: Any) -> bytes:
    buffer = io.BytesIO()
    _StatePickler(buffer, protocol=STATE_PICKLE_PROTOCOL).dump(value)
    return buffer.getvalue()


class _StatePickler(pickle.Pickler):
    def persistent_id(self, obj: Any) -> str | None:
        return "slave" if obj is _SLAVE else None


class _StateUnpickler(pickle.Unpickler):
    def persistent_load(self, pid: Any) -> Any:
        if pid == "slave":
            return _SLAVE
        raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
