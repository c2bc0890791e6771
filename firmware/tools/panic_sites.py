#!/usr/bin/env python3
"""Lists the panic call sites of a firmware image built with `--features panic-sites`.

Usage: panic_sites.py ELF  (needs arm-none-eabi-objdump). For each branch to a
`core::panicking` function it prints the function it sits in and the source line (the
innermost inlined location, from the line table). Exit status 1 when there is any.
"""
import re
import subprocess
import sys

elf = sys.argv[1]
dis = subprocess.run(
    ["arm-none-eabi-objdump", "-d", "-l", "-C", "--no-show-raw-insn", elf],
    check=True, capture_output=True, text=True,
).stdout
func = line = None
sites = []
for text in dis.splitlines():
    m = re.match(r"^[0-9a-f]+ <(.*)>:$", text)
    if m:
        func = m.group(1)
        continue
    m = re.match(r"^(/\S+|\S+\.rs):(\d+)", text)
    if m:
        line = f"{m.group(1)}:{m.group(2)}"
        continue
    m = re.search(r"\s(bl|b\.w|b)\s+[0-9a-f]+ <(core::panicking::[^>]*)>", text)
    if m and not (func or "").startswith("core::panicking"):
        sites.append((m.group(2), func, line))
for callee, fn, src in sites:
    print(f"{callee}\n    in {fn}\n    at {src}")
print(f"{len(sites)} panic call sites")
sys.exit(1 if sites else 0)
