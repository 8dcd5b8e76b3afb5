"""The Rerun web viewer's state and time control as protobuf messages, read and written by the `protobuf`
package (no hand-written codec).

The viewer's WebHandle answers `viewer_state()` with a GetViewerStateResponse and takes a ViewerControlRequest
in `viewer_control()` (the Viewer Control API of rerun 0.41). rerun-sdk ships neither `.proto` file nor
generated classes for them, and `rerun rrd` reads recordings, not a live viewer's state; so the fields this
check needs are declared here as a descriptor (their numbers and types as the viewer sends them), and
protobuf's own parser reads them, skipping every other field:

- GetViewerStateResponse: 3 recordings {2 timelines {1 timeline {1 name}}, 3 cursor {3 time {1 value}}},
  6 viewer_version, 7 loading {1 name}.
- ViewerControlRequest: 6 set_time_cursor {3 time {1 value}} (moves the active timeline's cursor, paused).
"""

from __future__ import annotations

from dataclasses import dataclass

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError

_PACKAGE = "heli_mj.rerun_viewer"
_FIELD = descriptor_pb2.FieldDescriptorProto
_MESSAGES = {
    # name: [(field name, number, type, repeated, message type)]
    "Name": [("name", 1, _FIELD.TYPE_STRING, False, None)],
    "Time": [("value", 1, _FIELD.TYPE_INT64, False, None)],
    "TimeHolder": [("time", 3, _FIELD.TYPE_MESSAGE, False, "Time")],
    "Timeline": [("timeline", 1, _FIELD.TYPE_MESSAGE, False, "Name")],
    "Recording": [
        ("timelines", 2, _FIELD.TYPE_MESSAGE, True, "Timeline"),
        ("cursor", 3, _FIELD.TYPE_MESSAGE, False, "TimeHolder"),
    ],
    "ViewerState": [
        ("recordings", 3, _FIELD.TYPE_MESSAGE, True, "Recording"),
        ("viewer_version", 6, _FIELD.TYPE_STRING, False, None),
        ("loading", 7, _FIELD.TYPE_MESSAGE, True, "Name"),
    ],
    "ControlRequest": [("set_time_cursor", 6, _FIELD.TYPE_MESSAGE, False, "TimeHolder")],
}
"""The subset of the viewer's messages this check reads and writes, as descriptor rows."""


def _message_classes() -> dict[str, type]:
    """The message classes of _MESSAGES, from a FileDescriptorProto built here (its own descriptor pool)."""
    file = descriptor_pb2.FileDescriptorProto(
        name="heli_mj_rerun_viewer.proto", package=_PACKAGE, syntax="proto3"
    )
    for name, fields in _MESSAGES.items():
        message = file.message_type.add(name=name)
        for field_name, number, kind, repeated, type_name in fields:
            label = _FIELD.LABEL_REPEATED if repeated else _FIELD.LABEL_OPTIONAL
            field = message.field.add(name=field_name, number=number, type=kind, label=label)
            if type_name:
                field.type_name = f".{_PACKAGE}.{type_name}"
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return {
        name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{_PACKAGE}.{name}"))
        for name in _MESSAGES
    }


MESSAGES = _message_classes()
"""The message classes by name (ViewerState, ControlRequest, ...)."""


@dataclass(frozen=True)
class ViewerState:
    """What the web viewer reports of itself (the fields the check needs).

    Attributes:
        version: the viewer's version, e.g. "0.41.0".
        loading: what it lists as still loading (each a name).
        recordings: how many recordings it has open.
        timelines: the timeline names of its open recordings.
        cursor_ns: where the time cursor of the last open recording sits [ns], or None.
    """

    version: str
    loading: tuple[str, ...]
    recordings: int
    timelines: tuple[str, ...]
    cursor_ns: int | None = None


def parse_viewer_state(data: bytes) -> ViewerState:
    """Read a GetViewerStateResponse (the fields of the module docstring; others are skipped).

    Raises:
        ValueError: not such a message (protobuf cannot parse it).
    """
    state = MESSAGES["ViewerState"]()
    try:
        state.ParseFromString(bytes(data))
    except DecodeError as e:
        raise ValueError(f"not a viewer state message: {e}") from None
    cursor = None
    for recording in state.recordings:
        if recording.HasField("cursor") and recording.cursor.HasField("time"):
            cursor = recording.cursor.time.value
    timelines = tuple(
        t.timeline.name for r in state.recordings for t in r.timelines if t.HasField("timeline")
    )
    return ViewerState(version=state.viewer_version, loading=tuple(item.name for item in state.loading),
                       recordings=len(state.recordings), timelines=timelines, cursor_ns=cursor)  # fmt: skip


def set_time_request(time_ns: int) -> bytes:
    """A ViewerControlRequest that moves the active timeline's cursor to time_ns [ns] and pauses."""
    request = MESSAGES["ControlRequest"]()
    request.set_time_cursor.time.value = int(time_ns)
    return request.SerializeToString()
