#!/usr/bin/env python3
"""Where a tick's instructions go: firmware/qemu-plugin/tbprofile.c's block counts mapped to the
(inlined) source functions with addr2line (firmware/README.md, "Where the instructions go").

Usage: profile.py ELF PROFILE PASSES [TOP]. Prints, per pass (tick), the instructions by
function, inclusive (every function on the inline chain of a block's first instruction, counted
once per block) and self (the innermost one), the TOP largest of each.
"""
import collections
import re
import subprocess
import sys

elf, path, passes = sys.argv[1], sys.argv[2], int(sys.argv[3])
top = int(sys.argv[4]) if len(sys.argv) > 4 else 40
blocks = []
for line in open(path):
    if line.startswith("#"):
        continue
    a, _, executed = line.split()
    blocks.append((int(a, 16), int(executed)))

# addr2line -i prints the inline chain, innermost first, for each address; -a marks each address
args = ["arm-none-eabi-addr2line", "-a", "-f", "-i", "-C", "-e", elf] + [hex(a) for a, _ in blocks]
out = subprocess.run(args, check=True, capture_output=True, text=True).stdout.splitlines()
chains, cur = [], None
i = 0
while i < len(out):
    if out[i].startswith("0x"):
        cur = []
        chains.append(cur)
        i += 1
        continue
    name = out[i]
    where = out[i + 1] if i + 1 < len(out) else ""
    cur.append((name, where))
    i += 2


def short(name):
    name = re.sub(r"<[^<>]*>", "", re.sub(r"<[^<>]*>", "", re.sub(r"<[^<>]*>", "", name)))
    return name.replace("smqt_core::", "")


incl, self_ = collections.Counter(), collections.Counter()
total = 0
for (a, n), chain in zip(blocks, chains):
    total += n
    names = [short(c[0]) for c in chain] or ["?"]
    self_[names[0]] += n
    for nm in set(names):
        incl[nm] += n
print(f"instructions per pass: {total / passes:.0f}")
print("inclusive (per pass):")
for nm, n in incl.most_common(top):
    print(f"  {n / passes:9.0f}  {nm}")
print("self (per pass):")
for nm, n in self_.most_common(top):
    print(f"  {n / passes:9.0f}  {nm}")
