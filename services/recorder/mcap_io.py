"""MCAP layout of an accessibot recording (pure file I/O, no Zenoh).

Every bus sample is stored on a channel named by its full key (``accessibot/<robot>/...``),
message encoding ``msgpack`` (registered in the MCAP spec) with the topic's JSON Schema, the
payload exactly as it crossed the bus (replay is byte-exact), with the receive time as log_time
and the sender's timestamp as publish_time. The Foxglove channels (foxglove_channels.py:
``/<robot>/camera/color``, ``/<robot>/nisa/level``, ...) sit beside them in the same file;
replay ignores them.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO, Iterator

from mcap.reader import McapReader, make_reader
from mcap.writer import CompressionType, Writer

from schemas.topics import ROOT, health_topic, topic_for_key
from services.runtime.state import open_private

if TYPE_CHECKING:  # replay reads recordings without the Foxglove SDK
    from .foxglove_channels import ChannelSpec, ViewerMessage

#: the registered MCAP message encoding of the exact bus payloads
BUS_ENCODING = "msgpack"
#: what recordings made before the registered name was used carry (still replayed)
LEGACY_BUS_ENCODINGS = ("accessibot-msgpack",)


class RecordingError(ValueError):
    """A recording file that cannot be read (one-line message naming the file)."""


@dataclass(frozen=True)
class BusRecord:
    """One recorded bus sample."""

    key: str
    log_time_ns: int
    publish_time_ns: int
    payload: bytes


class RecordingWriter:
    """Append bus samples and Foxglove channel messages to an MCAP file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        # images and words of participants: readable by the user only
        self._fh: BinaryIO = open_private(self.path, "wb")
        self._writer = Writer(self._fh, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="accessibot-recorder")
        self._channels: dict[str, int] = {}
        self._schemas: dict[tuple[str, str], int] = {}
        self._seq = 0
        self.count = 0
        self.viewer_count = 0

    def _schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = self._schemas.get((name, encoding))
        if sid is None:
            sid = self._schemas[(name, encoding)] = self._writer.register_schema(
                name=name, encoding=encoding, data=data
            )
        return sid

    def declare_bus_channel(self, key: str) -> int:
        """The msgpack channel of bus key ``key`` (its topic's JSON Schema when it has one)."""
        cid = self._channels.get(key)
        if cid is None:
            topic = topic_for_key(key)
            parts = key.split("/")
            if topic is None and len(parts) == 4 and parts[3] == "health":
                topic = health_topic(parts[2])  # a tool's own health (demo, probes)
            sid = (
                0
                if topic is None
                else self._schema(
                    topic.message.KIND,
                    "jsonschema",
                    json.dumps(topic.message.model_json_schema()).encode(),
                )
            )
            cid = self._channels[key] = self._writer.register_channel(
                topic=key, message_encoding=BUS_ENCODING, schema_id=sid
            )
        return cid

    def declare_viewer_channel(self, spec: "ChannelSpec") -> int:
        """The Foxglove channel ``spec`` (declared once; a recording declares all at its start)."""
        cid = self._channels.get(spec.topic)
        if cid is None:
            sid = self._schema(spec.schema_name, spec.schema_encoding, spec.schema_data)
            cid = self._channels[spec.topic] = self._writer.register_channel(
                topic=spec.topic, message_encoding=spec.message_encoding, schema_id=sid
            )
        return cid

    def write(self, key: str, payload: bytes, *, log_time_ns: int, publish_time_ns: int) -> None:
        cid = self.declare_bus_channel(key)
        self._seq += 1
        self._writer.add_message(
            channel_id=cid,
            log_time=log_time_ns,
            data=payload,
            publish_time=publish_time_ns,
            sequence=self._seq,
        )
        self.count += 1

    def write_viewer(self, msg: "ViewerMessage") -> None:
        cid = self.declare_viewer_channel(msg.channel)
        self._writer.add_message(
            channel_id=cid, log_time=msg.time_ns, publish_time=msg.time_ns, data=msg.data
        )
        self.viewer_count += 1

    def close(self) -> None:
        self._writer.finish()
        self._fh.close()


@contextmanager
def open_recording(path: str | Path) -> Iterator[McapReader]:
    """An MCAP reader over the file at `path`; a missing file, or anything that fails while the
    file is read inside the block, is one line of RecordingError."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    try:
        with open(path, "rb") as fh:
            yield make_reader(fh)
    except RecordingError:
        raise
    except Exception as exc:
        raise RecordingError(
            f"{path}: not a readable MCAP recording ({type(exc).__name__}: {exc})".splitlines()[0]
        ) from None


def read_bus_records(path: str | Path) -> Iterator[BusRecord]:
    """Bus samples of a recording in log-time order (viewer channels skipped)."""
    with open_recording(path) as reader:
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.message_encoding not in (
                BUS_ENCODING,
                *LEGACY_BUS_ENCODINGS,
            ) or not channel.topic.startswith(ROOT + "/"):
                continue
            yield BusRecord(
                channel.topic, message.log_time, message.publish_time, bytes(message.data)
            )
