"""A bag whose recorder died before closing it (SIGKILL, power loss) read back.

    bag_recover BAG [-o OUTPUT]

bag_record flushes its MCAP chunk every FLUSH_PERIOD (BagWriter.flush), so the file holds
every message up to the last flush, but no summary, no footer and no metadata.yaml: rosbags
cannot open it. The `mcap` package's stream reader reads it record by record up to where
the file ends; this writes those messages again as a complete bag (default `<bag>.recovered`
beside it), which every reader opens. humanoid_common.bag_io.open_reader does this by itself.
Exit status 2: not a crashed MCAP bag, or nothing to recover.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path

from humanoid_common.bag_io import BagError, BagWriter

RECOVERED_SUFFIX = ".recovered"


def crashed_mcap(path: Path) -> Path | None:
    """The MCAP file of a bag directory that was never closed (no metadata.yaml), or None."""
    if not path.is_dir() or (path / "metadata.yaml").is_file():
        return None
    files = sorted(path.glob("*.mcap"))
    return files[0] if len(files) == 1 else None


def read_crashed(mcap_file: Path) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, message type, log time ns, serialized bytes) of every complete message record,
    in file order, up to where the file ends (a record cut by the crash is dropped)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    with open(mcap_file, "rb") as f:
        records = StreamReader(f, skip_magic=False, emit_chunks=False).records
        while True:
            try:
                record = next(records)
            except (StopIteration, McapError, EOFError):
                return  # the end of what the recorder flushed
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
            elif isinstance(record, Message) and record.channel_id in channels:
                topic, msgtype = channels[record.channel_id]
                yield topic, msgtype, record.log_time, bytes(record.data)


def recover(path: Path, out: Path | None = None) -> Path:
    """Write the crashed bag at `path` again as a complete bag (`out`, default
    `<path>.recovered`; reused when it exists already); its path. BagError when `path` is
    not a crashed MCAP bag or holds no complete message."""
    mcap_file = crashed_mcap(path)
    if mcap_file is None:
        raise BagError(f"{path} is not an unclosed MCAP bag (a directory with one .mcap and no metadata.yaml)")
    out = out or path.with_name(path.name + RECOVERED_SUFFIX)
    if out.exists():
        return out
    writer: BagWriter | None = None
    try:
        for topic, msgtype, log_time, data in read_crashed(mcap_file):
            if writer is None:
                writer = BagWriter(out, "mcap")
            if writer.add_topic(topic, msgtype, ()):
                writer.write(topic, log_time, data)
    finally:
        if writer is not None:
            writer.close()
    if writer is None:
        raise BagError(f"{mcap_file}: no complete message to recover (the recorder died before its first flush)")
    print(f"bag_recover: {path} was not closed; {sum(writer.counts.values())} messages recovered into {out}",
          file=sys.stderr, flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bag_recover", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", type=Path)
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        print(recover(args.bag, args.output))
    except BagError as err:
        print(f"bag_recover: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
