"""A small reader of MCAP files (https://mcap.dev/spec) as cas writes them:
the data section's records in order, chunks uncompressed (`cas::mcap::Writer`
writes no compression; a compressed chunk is refused with a clear error).

    from mcap_read import read_messages, McapError
    for topic, log_time_ns, data in read_messages("run.mcap"): ...

Only the standard library; no CRC is checked (the tests read every file cas
writes with the reference reader, @mcap/core, which checks them).
"""

import struct

MAGIC = b"\x89MCAP0\r\n"
OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x04, 0x05, 0x06, 0x0F, 0x02


class McapError(Exception):
    """A file that is not MCAP, is truncated, or uses what this reader lacks."""


def _string(buf, off):
    (n,) = struct.unpack_from("<I", buf, off)
    off += 4
    if off + n > len(buf):
        raise McapError("string runs past its record")
    return buf[off:off + n].decode("utf-8"), off + n


def _records(buf, off, end):
    """(opcode, content) of the records in buf[off:end]."""
    while off < end:
        if off + 9 > end:
            raise McapError("truncated record header at byte %d" % off)
        op, n = struct.unpack_from("<BQ", buf, off)
        off += 9
        if off + n > end:
            raise McapError("record of %d bytes at byte %d runs past the end (file truncated?)" % (n, off - 9))
        yield op, buf[off:off + n]
        off += n


def read_messages(path, topics=None):
    """Yields (topic, log_time_ns, data bytes) for every message of the file
    in the order written (for cas: by log time), only those of `topics`
    (a set) if given. Raises McapError for a malformed file, OSError if it
    cannot be read."""
    with open(path, "rb") as f:
        buf = f.read()
    if buf[:8] != MAGIC:
        raise McapError("not an MCAP file (no magic)")
    channels = {}
    try:
        yield from _walk(buf, 8, len(buf), channels, topics)
    except struct.error as e:
        raise McapError("malformed record: %s" % e)


def _walk(buf, off, end, channels, topics):
    """The messages of the records in buf[off:end], chunks opened; stops at
    the Data End (the summary section repeats the channels, nothing more)."""
    for op, c in _records(buf, off, end):
        if op == OP_CHANNEL:
            cid, _schema = struct.unpack_from("<HH", c, 0)
            channels[cid], _ = _string(c, 4)
        elif op == OP_MESSAGE:
            cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", c, 0)
            if cid not in channels:
                raise McapError("message on unknown channel %d" % cid)
            if topics is None or channels[cid] in topics:
                yield channels[cid], log_time, c[22:]
        elif op == OP_CHUNK:
            compression, o = _string(c, 28)  # after start and end time, uncompressed size, CRC
            if compression:
                raise McapError("chunk compressed with '%s': only uncompressed chunks are read" % compression)
            (n,) = struct.unpack_from("<Q", c, o)
            yield from _walk(c, o + 8, o + 8 + n, channels, topics)
        elif op in (OP_DATA_END, OP_FOOTER):
            return
