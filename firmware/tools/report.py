#!/usr/bin/env python3
"""Figures of the firmware runs (scripts/firmware.sh): sizes, stack, instruction counts.

Usage: report.py OUT_DIR M7_ELF M4_ELF. Reads OUT_DIR/{m7,m4}.txt (firmware output) and
OUT_DIR/{m7,m4}-insns.txt (tickcount plugin: an empty begin/end pair first, then one count per
tick in the firmware's order: S3QT, S2QT, robust S3QT (r3qt), robust S2QT (r2qt)).
"""
import statistics
import struct
import subprocess
import sys
from pathlib import Path

out, elfs = Path(sys.argv[1]), {"m7": sys.argv[2], "m4": sys.argv[3]}
KINDS = ("s3qt", "s2qt", "r3qt", "r2qt")  # in the firmware's order
CLOCK = {"m7": (216e6, "216 MHz Cortex-M7 (STM32F7, PX4 FMUv5)"),
         "m4": (168e6, "168 MHz Cortex-M4F (STM32F4, PX4 FMUv2-v4)")}


def sections(elf):
    txt = subprocess.run(["arm-none-eabi-size", "-A", elf], check=True,
                         capture_output=True, text=True).stdout
    sizes = {}
    for line in txt.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def data_bytes(elf):
    """Bytes of the recorded states (the S3QT, S2QT statics) in flash."""
    txt = subprocess.run(["arm-none-eabi-nm", "-S", "-C", elf], check=True,
                         capture_output=True, text=True).stdout
    total = 0
    for line in txt.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3].split("::")[-1] in ("S3QT", "S2QT"):
            total += int(parts[1], 16)
    return total


def firmware(name):
    """Stack depth and allocator iterations of every tick, and the tick objects' sizes."""
    rows = {k: [] for k in KINDS}
    iters = {k: [] for k in KINDS}
    ram = {}
    for line in (out / f"{name}.txt").read_text().splitlines():
        p = line.split()
        if p and p[0] in rows:
            rows[p[0]].append(int(p[2]))
            iters[p[0]].append(int(struct.unpack(">d", bytes.fromhex(p[3 + 7]))[0]))
        elif p and p[0] == "ram":
            ram = {p[i]: int(p[i + 1]) for i in range(1, len(p) - 1, 2)}
    return rows, iters, ram


def insns(name, counts_per_kind):
    vals = [int(l) for l in (out / f"{name}-insns.txt").read_text().splitlines()
            if l and not l.startswith("#")]
    empty, rest = vals[0], vals[1:]
    assert len(rest) == sum(counts_per_kind.values()), f"{name}: {len(rest)} counts for {counts_per_kind}"
    counts, at = {}, 0
    for kind in KINDS:
        n = counts_per_kind[kind]
        counts[kind] = [v - empty for v in rest[at:at + n]]
        at += n
    return empty, counts


for name in ("m7", "m4"):
    sec = sections(elfs[name])
    states = data_bytes(elfs[name])
    flash = sec.get(".vector_table", 0) + sec.get(".text", 0) + sec.get(".rodata", 0) + sec.get(".data", 0)
    rows, iters, ram = firmware(name)
    empty, counts = insns(name, {k: len(v) for k, v in rows.items()})
    hz, part = CLOCK[name]
    print(f"[{name}] {'Cortex-M7, mps2-an500' if name == 'm7' else 'Cortex-M4F, mps2-an386'}")
    print(f"  flash: .text {sec.get('.text', 0)} B, .rodata {sec.get('.rodata', 0)} B "
          f"(of which recorded states {states} B), .vector_table {sec.get('.vector_table', 0)} B, "
          f".data {sec.get('.data', 0)} B -> image without the states {flash - states} B")
    print(f"  static RAM: .data {sec.get('.data', 0)} B, .bss {sec.get('.bss', 0)} B")
    print(f"  tick objects (parameters + solver state, on main's stack): "
          f"S3QT {ram.get('s3qt')} B, S2QT {ram.get('s2qt')} B; robust (+ command history, "
          f"observer) S3QT {ram.get('r3qt')} B, S2QT {ram.get('r2qt')} B")
    print(f"  marker overhead (empty begin/end): {empty} instructions (subtracted)")
    groups = [("s3qt", "s3qt", lambda i: True), ("s3qt", "s3qt, SOCP iterating", lambda i: i > 0),
              ("s3qt", "s3qt, no iteration", lambda i: i == 0), ("s2qt", "s2qt", lambda i: True),
              ("r3qt", "robust s3qt", lambda i: True), ("r3qt", "robust s3qt, SOCP iterating", lambda i: i > 0),
              ("r3qt", "robust s3qt, no iteration", lambda i: i == 0), ("r2qt", "robust s2qt", lambda i: True)]
    for kind, label, keep in groups:
        sel = [k for k, i in enumerate(iters[kind]) if keep(i)]
        if not sel:
            continue
        c = [counts[kind][k] for k in sel]
        st = [rows[kind][k] for k in sel]
        it = [iters[kind][k] for k in sel]
        med = statistics.median(c)
        print(f"  {label}: {len(c)} ticks (allocator iterations {min(it)}-{max(it)}); stack high-water max {max(st)} B (median {statistics.median(st):.0f}); "
              f"instructions min {min(c)} median {med:.0f} mean {statistics.mean(c):.0f} max {max(c)}; "
              f"at 1 instruction/cycle on a {part}: median {med / hz * 1e6:.1f} us, max {max(c) / hz * 1e6:.1f} us")
