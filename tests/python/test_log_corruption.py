"""Damaged logs (issue #24): bits flipped in a log's chunk payloads, message data, chunk headers,
message indexes, metadata and summary section.

The independent references: the Python `mcap` package's `StreamReader(validate_crcs=True)`
(chunk and data section CRCs), the summary CRC computed here with `zlib.crc32`, and each chunk's
CRC computed here byte by byte (`zstandard` decompression, `zlib.crc32` over the records),
which says exactly which chunks are damaged and, from the undamaged file's message indexes, how
many messages they held.

For every flip the reference calls damaged: `smqt summary` and `smqt plot` exit 2 and name each
damaged chunk with its message count; `smqt recover` copies what is whole, names the dropped
chunks, writes a copy the reference reads whole (so no damaged byte got a fresh CRC), holds
exactly the messages of the undamaged chunks, and whose `smqt summary` exits 3 (a recovered
run, not a completed one). An undamaged log reads without complaint.
"""

from __future__ import annotations

import io
import random
import struct
import subprocess
import zlib
from pathlib import Path

import pytest

from conftest import smqt_bin

stream_reader = pytest.importorskip("mcap.stream_reader")
zstandard = pytest.importorskip("zstandard")

TIMEOUT = 120
SEED = 24


@pytest.fixture(scope="module")
def smqt() -> str:
    return smqt_bin()


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=TIMEOUT)


def records(b: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, body length) of each top-level record of the data section, by hand."""
    out, at = [], 8
    end = len(b) - 8
    while at + 9 <= end:
        op = b[at]
        (n,) = struct.unpack_from("<Q", b, at + 1)
        out.append((at, op, n))
        if op == 0x0F:  # data end: the summary section follows
            break
        at += 9 + n
    return out


def chunk_ok(b: bytes, at: int) -> bool:
    """The chunk record at `at`: its records decompress and their CRC-32 is the stored one."""
    try:
        (n,) = struct.unpack_from("<Q", b, at + 1)
        body = b[at + 9 : at + 9 + n]
        if b[at] != 0x06 or len(body) != n:
            return False
        size, crc, clen = struct.unpack_from("<QII", body, 16)
        comp = body[32 : 32 + clen]
        (rlen,) = struct.unpack_from("<Q", body, 32 + clen)
        data = body[40 + clen : 40 + clen + rlen]
        if comp == b"zstd":
            data = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        elif comp != b"":
            return False
        return len(data) == size and (crc == 0 or zlib.crc32(data) == crc)
    except Exception:
        return False


def message_counts(b: bytes) -> dict[int, int]:
    """Messages of each chunk (by offset) of an undamaged file, from its message indexes."""
    counts: dict[int, int] = {}
    last = None
    for at, op, n in records(b):
        if op == 0x06:
            last = at
            counts[at] = 0
        elif op == 0x07 and last is not None:
            (rlen,) = struct.unpack_from("<I", b, at + 9 + 2)
            counts[last] += rlen // 16
    return counts


def reference_whole(b: bytes) -> bool:
    """The independent reader with CRC checks reads the file to its end, and the summary CRC
    (computed here) matches."""
    try:
        for _ in stream_reader.StreamReader(io.BytesIO(b), validate_crcs=True).records:
            pass
    except Exception:
        return False
    fo = len(b) - 8 - 29
    start, _, crc = struct.unpack_from("<QQI", b, fo + 9)
    return not (start and crc and zlib.crc32(b[start : fo + 25]) != crc)


def message_total(b: bytes) -> int:
    n = 0
    for rec in stream_reader.StreamReader(io.BytesIO(b), validate_crcs=True).records:
        n += type(rec).__name__ == "Message"
    return n


@pytest.fixture(scope="module")
def base(smqt, tmp_path_factory) -> bytes:
    d = tmp_path_factory.mktemp("corrupt")
    log = d / "base.mcap"
    r = run(smqt, "run", "--builtin", "s2qt-rectangle", "--duration", "6", "-o", str(log), "-q")
    assert r.returncode == 0, r.stderr
    b = log.read_bytes()
    assert reference_whole(b)
    return b


def flips(b: bytes) -> list[tuple[str, int]]:
    """(what, byte) of the bits flipped: a spread over every region of the file."""
    rng = random.Random(SEED)
    recs = records(b)
    chunks = [r for r in recs if r[1] == 0x06]
    out = []
    for at, _, n in chunks:
        out.append(("chunk payload", at + 9 + n - rng.randrange(1, n // 2)))
    for at, _, n in chunks[1::2]:
        out.append(("chunk header crc", at + 9 + 24))
        out.append(("chunk header size", at + 9 + 16))
        out.append(("chunk header time", at + 9 + rng.randrange(0, 16)))
        out.append(("chunk record length", at + 1 + rng.randrange(0, 5)))
    for at, _, n in [r for r in recs if r[1] == 0x0C]:
        out.append(("metadata", at + 9 + rng.randrange(0, n)))
    for at, _, n in [r for r in recs if r[1] == 0x07][::7]:
        out.append(("message index", at + 9 + rng.randrange(0, n)))
    fo = len(b) - 8 - 29
    (start,) = struct.unpack_from("<Q", b, fo + 9)
    for _ in range(6):
        out.append(("summary", rng.randrange(start, fo)))
    out.append(("data end crc", start - 2))
    return out


def test_an_undamaged_log_reads_without_complaint(smqt, base, tmp_path):
    log = tmp_path / "whole.mcap"
    log.write_bytes(base)
    r = run(smqt, "summary", str(log), "-q")
    assert r.returncode == 0, r.stderr
    r = run(smqt, "recover", str(log), "-o", str(tmp_path / "copy.mcap"))
    assert r.returncode == 0, r.stderr
    assert "damaged" not in r.stderr


def test_every_flip_is_refused_and_recovered_without_laundering(smqt, base, tmp_path):
    counts = message_counts(base)
    total = sum(counts.values())
    chunks = sorted(counts)
    rng = random.Random(SEED + 1)
    failures = []
    cases = flips(base)
    assert len(cases) >= 30
    for i, (what, pos) in enumerate(cases):
        b = bytearray(base)
        b[pos] ^= 1 << rng.randrange(8)
        b = bytes(b)
        assert not reference_whole(b), f"{what} @{pos}: the reference finds no damage"
        bad_chunks = [at for at in chunks if not chunk_ok(b, at)]
        log = tmp_path / f"c{i}.mcap"
        log.write_bytes(b)

        def fail(msg: str) -> None:
            failures.append(f"{what} @{pos}: {msg}")

        s = run(smqt, "summary", str(log))
        if s.returncode != 2:
            fail(f"summary exits {s.returncode}: {s.stderr[-300:]}")
        if "damaged" not in s.stderr:
            fail(f"summary does not say damaged: {s.stderr[-300:]}")
        # a flipped bit inside a chunk's payload: exactly that chunk, with its message count
        if what == "chunk payload":
            for at in bad_chunks:
                k = chunks.index(at)
                want = f"chunk {k + 1} of {len(chunks)} (byte {at}; {counts[at]} messages"
                if want not in s.stderr:
                    fail(f"summary does not name {want!r}: {s.stderr[-400:]}")
        p = run(smqt, "plot", str(log), "-o", str(tmp_path / f"c{i}.png"), "-q")
        if p.returncode != 2:
            fail(f"plot exits {p.returncode}")
        out = tmp_path / f"r{i}.mcap"
        r = run(smqt, "recover", str(log), "-o", str(out), "-q")
        if r.returncode != 0:
            # only when nothing could be read at all
            if r.returncode != 2 or "damaged" not in r.stderr:
                fail(f"recover exits {r.returncode}: {r.stderr[-300:]}")
            continue
        if "damaged" not in r.stderr:
            fail("recover says nothing of the damage")
        for at in bad_chunks:
            if f"byte {at};" not in r.stderr:
                fail(f"recover does not name the dropped chunk at byte {at}")
        copy = out.read_bytes()
        if not reference_whole(copy):
            fail("the recovered copy is not whole for the reference")
            continue
        kept = message_total(copy)
        if bad_chunks and kept != total - sum(counts[at] for at in bad_chunks):
            # a broken record length loses the region up to the next chunk too: never more
            # than what is whole
            if what != "chunk record length" or kept > total - sum(counts[at] for at in bad_chunks):
                fail(f"the copy holds {kept} messages, want {total} - the damaged chunks'")
        if kept > total:
            fail(f"the copy holds {kept} > {total} messages")
        s2 = run(smqt, "summary", str(out), "-q")
        if s2.returncode != 3:
            fail(f"summary of the recovered copy exits {s2.returncode}")
    assert not failures, "\n".join(failures)
