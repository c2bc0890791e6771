#!/usr/bin/env python3
"""Hostile-input trial of the `smqt` command line (issue #24).

    python3 hostile_trial.py --smqt /path/to/smqt --out results.json [--repo /path/to/smqt-repo]
                             [--work DIR] [--only SURFACE[,SURFACE]] [--filter SUBSTR]

Generates 1,039 hostile inputs over every surface of issue #24 (study files and sweep
outputs, sweep-plot tables, flight files, damaged logs, scenario files, command-line
arguments, design files), runs each with a timeout, classifies it as handled or mishandled
with the reason, prints a summary table and writes per-case JSON.

Python 3 standard library only; every input is generated under --work (default: a fresh
temporary folder), nothing is sent on the network except a few `smqt fly` tries against
127.0.0.1 ports nobody listens on (short preflight timeouts).
"""

import argparse
import json
import math
import os
import random
import re
import shutil
import stat
import struct
import subprocess
import sys
import tempfile
import time

TIMEOUT = 30
EXIT_RULE = "README: 0 success, 1 pass criteria failed, 2 bad input, 3 run failed, 130 interrupted"

# ----------------------------------------------------------------------------------------
# what counts as mishandled in any output

DEBUG_PATTERNS = [
    r"Os \{ code", r"IoError\(", r"ImageError", r"Custom \{", r"kind: [A-Z][a-zA-Z]+",
    r"\b[A-Z][A-Za-z]+Error \{", r"\b[A-Z][A-Za-z]+ \{ [a-z_]+: ", r"Error\(\"", r"Some\(",
    r"called `(Option|Result)::unwrap", r"RUST_BACKTRACE", r"thread '.*' ",
    r"ParquetError", r"ArrowError", r"McapError", r"\bSyntax\(", r"Utf8Error",
]
DEBUG_RE = re.compile("|".join(DEBUG_PATTERNS))
LONG_NUMBER_RE = re.compile(r"\d{21,}")
NUMBER_RE = re.compile(r"\d[\d.]{20,}")
FILE_LEVEL_RE = re.compile(r"too large|cannot read|cannot open|director|FIFO|not a regular|No such file|"
                           r"is a device|not valid UTF-8|not UTF-8|is empty")
# control characters that must never reach a terminal raw (tab and newline are text)
C0_RE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
CTRL_RE = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\u202a-\u202e\u2066-\u2069]")
# a source excerpt line of a located error: "12 | text" or "   |"
EXCERPT_RE = re.compile(r"^\s*\d*\s*\|")
LOCATION_RE = re.compile(r":\d+:\d+")
NONFINITE_TEXT_RE = re.compile(r"(?<![A-Za-z_])(NaN|nan|inf|-inf|Infinity)(?![A-Za-z_])")


def first_lines(text, n=4):
    lines = [l for l in text.splitlines() if l.strip()]
    return "\n".join(lines[:n])


def non_excerpt(text):
    return "\n".join(l for l in text.splitlines() if not EXCERPT_RE.match(l))


def json_nonfinite(text):
    """True when a JSON document holds NaN / Infinity (Python's json accepts them)."""
    found = []

    def const(name):
        found.append(name)
        return None

    try:
        json.loads(text, parse_constant=const)
    except ValueError:
        # several documents or text: scan tokens
        return bool(re.search(r"(?<![\"A-Za-z])(NaN|-?Infinity)(?![\"A-Za-z])", text))
    return bool(found)


# ----------------------------------------------------------------------------------------
# small TOML text helpers (line based; the inputs are ours)

def set_key(text, section, key, value):
    """Set `key = value` in `[section]` (top level when section is None); add it when absent,
    adding the section at the end when it is absent too."""
    lines = text.split("\n")
    cur = None
    start = None
    end = len(lines)
    for i, l in enumerate(lines):
        s = l.strip()
        if s.startswith("[") and not s.startswith("[["):
            name = s.strip("[]").strip()
            if cur == section and start is not None:
                end = i
                break
            cur = name
            if name == section:
                start = i
        elif s.startswith("[["):
            if cur == section and start is not None:
                end = i
                break
            cur = "[[" + s.strip("[]").strip()
    if section is None:
        start = -1
        for i, l in enumerate(lines):
            if l.strip().startswith("["):
                end = i
                break
    if start is None:
        return text.rstrip("\n") + f"\n\n[{section}]\n{key} = {value}\n"
    for i in range(start + 1, end):
        m = re.match(r"\s*([A-Za-z0-9_\"\.-]+)\s*=", lines[i])
        if m and m.group(1) == key:
            lines[i] = f"{key} = {value}"
            return "\n".join(lines)
    lines.insert(start + 1 if section is not None else end, f"{key} = {value}")
    return "\n".join(lines)


def del_section(text, section):
    out, skip = [], False
    for l in text.split("\n"):
        s = l.strip()
        if s.startswith("["):
            name = s.strip("[]").strip()
            skip = name == section or name.startswith(section + ".")
        if not skip:
            out.append(l)
    return "\n".join(out)


def del_key(text, section, key):
    lines = text.split("\n")
    cur = None
    for i, l in enumerate(lines):
        s = l.strip()
        if s.startswith("["):
            cur = s.strip("[]").strip()
            continue
        m = re.match(r"\s*([A-Za-z0-9_]+)\s*=", l)
        if m and m.group(1) == key and cur == section:
            del lines[i]
            break
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------
# the trial

class Trial:
    def __init__(self, smqt, repo, work):
        self.smqt = os.path.abspath(smqt)
        self.repo = os.path.abspath(repo)
        self.work = os.path.abspath(work)
        self.cases_dir = os.path.join(self.work, "cases")
        os.makedirs(self.cases_dir, exist_ok=True)
        self.fixtures = os.path.join(self.work, "fixtures")
        os.makedirs(self.fixtures, exist_ok=True)
        self.cases = []
        self.rng = random.Random(24)
        # a file outside every case folder: no case may touch it
        self.sentinel = os.path.join(self.work, "SENTINEL.txt")
        with open(self.sentinel, "w") as f:
            f.write("outside every case folder\n")

    # -- registration --------------------------------------------------------------------
    def add(self, surface, name, setup, steps, expect, **kw):
        """setup(d) -> dict of substitutions (runs in the case folder d);
        steps: list of argv lists (strings may hold {name} substitutions);
        expect: per step, a set of allowed outcomes among 'ok' (0), 'fail' (1), 'bad' (2),
        'run' (3); or a special rule name."""
        self.cases.append(dict(surface=surface, name=name, setup=setup, steps=steps,
                               expect=expect, **kw))

    # -- fixtures ------------------------------------------------------------------------
    def run_raw(self, argv, cwd, timeout=TIMEOUT, env=None):
        t0 = time.monotonic()
        try:
            p = subprocess.run(argv, cwd=cwd, stdin=subprocess.DEVNULL, capture_output=True,
                               timeout=timeout, env=env)
            rc, out, err, hung = p.returncode, p.stdout, p.stderr, False
        except subprocess.TimeoutExpired as e:
            rc, out, err, hung = None, e.stdout or b"", e.stderr or b"", True
        return dict(rc=rc, out=out.decode("utf-8", "replace"), err=err.decode("utf-8", "replace"),
                    hung=hung, secs=round(time.monotonic() - t0, 3))

    def make_fixtures(self):
        fx = self.fixtures
        S = self.smqt
        self.logs = {}
        for name, scen, dur in [("rect", "s2qt-rectangle", "0.5"), ("pose", "s3qt-pose", "0.5"),
                                ("imp", "s2qt-impedance", "0.3")]:
            out = os.path.join(fx, name + ".mcap")
            r = self.run_raw([S, "run", os.path.join(self.repo, "scenarios", scen + ".toml"),
                              "--duration", dur, "-o", out, "-q"], fx)
            if not os.path.exists(out):
                raise SystemExit(f"could not make the fixture log {out}: {r}")
            self.logs[name] = out
        # a good results table (several axis types)
        study = os.path.join(fx, "good-study.toml")
        with open(study, "w") as f:
            f.write(GOOD_STUDY_TABLE)
        self.table = os.path.join(fx, "good.parquet")
        r = self.run_raw([S, "sweep", study, "-o", self.table, "--workers", "1", "-q"], fx)
        if r["rc"] != 0:
            raise SystemExit(f"could not make the fixture table: {r}")
        with open(os.path.join(self.repo, "scenarios", "s2qt-rectangle.toml")) as f:
            self.rect = short(f.read())
        with open(os.path.join(self.repo, "scenarios", "s3qt-pose.toml")) as f:
            self.pose = short(f.read())
        with open(os.path.join(self.repo, "designs", "s3qt-optimize.toml")) as f:
            self.design = f.read().replace("budget = 600", "budget = 20")

    # -- running -------------------------------------------------------------------------
    def snapshot_outside(self):
        devs = {}
        for d in ("/dev/null", "/dev/zero", "/dev/full"):
            try:
                st = os.lstat(d)
                devs[d] = (stat.S_ISCHR(st.st_mode), st.st_rdev)
            except OSError:
                devs[d] = None
        with open(self.sentinel) as f:
            sent = f.read()
        return dict(devs=devs, sentinel=sent, work=sorted(os.listdir(self.work)),
                    cases=set(os.listdir(self.cases_dir)))

    def run_case(self, idx, c):
        d = os.path.join(self.cases_dir, f"{idx:03d}")
        if os.path.exists(d):
            make_writable(d)
            shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        subs = dict(d=d, smqt=self.smqt, repo=self.repo, fx=self.fixtures)
        try:
            extra = c["setup"](d)
            extra = extra if isinstance(extra, dict) else {}
        except Exception as e:  # a harness error, not smqt's
            return dict(verdict="harness-error", reasons=[f"setup failed: {e!r}"], steps=[])
        subs.update(extra)
        text = ""
        for fn in os.listdir(d):
            p = os.path.join(d, fn)
            if os.path.isfile(p) and os.path.getsize(p) < 2_000_000:
                with open(p, "rb") as f:
                    text += f.read().decode("utf-8", "replace")
        subs["_input_text"] = text
        before = self.snapshot_outside()
        before["cases"].add(f"{idx:03d}")
        steps = []
        for argv in c["steps"]:
            argv = [a.format(**subs) if isinstance(a, str) and "{" in a and "}" in a else
                    os.fsdecode(a) if isinstance(a, bytes) else a for a in argv]
            argv = [self.smqt if a == "SMQT" else a for a in argv]
            pre_out = output_state(argv, d)
            r = self.run_raw(argv, d, timeout=c.get("timeout", TIMEOUT))
            r["argv"] = argv
            r["post"] = output_state(argv, d)
            r["pre"] = pre_out
            steps.append(r)
        after = self.snapshot_outside()
        reasons = classify(c, steps, before, after, d, subs)
        cleanup = c.get("cleanup")
        if cleanup:
            cleanup(d)
        return dict(verdict="mishandled" if reasons else "handled", reasons=reasons, steps=steps,
                    dir=d)


def make_writable(d):
    for root, dirs, files in os.walk(d):
        for x in dirs:
            try:
                os.chmod(os.path.join(root, x), 0o755)
            except OSError:
                pass
    try:
        os.chmod(d, 0o755)
    except OSError:
        pass


def output_state(argv, cwd):
    """The -o target's state: None (absent), 'dir', 'fifo', 'chr', or (size, head bytes)."""
    if "-o" in argv:
        i = argv.index("-o")
    elif "--output" in argv:
        i = argv.index("--output")
    else:
        return "n/a"
    if i + 1 >= len(argv):
        return "n/a"
    p = argv[i + 1]
    if not p:
        return "n/a"
    p = p if os.path.isabs(p) else os.path.join(cwd, p)
    try:
        st = os.lstat(p)
    except OSError:
        return None
    if stat.S_ISDIR(st.st_mode):
        return "dir"
    if stat.S_ISFIFO(st.st_mode):
        return "fifo"
    if stat.S_ISCHR(st.st_mode):
        return "chr"
    if stat.S_ISLNK(st.st_mode):
        return "link"
    try:
        with open(p, "rb") as f:
            head = f.read(16)
            f.seek(max(0, st.st_size - 16))
            tail = f.read(16)
    except OSError:
        head = tail = b""
    return [st.st_size, head.hex(), tail.hex(), st.st_mtime_ns]


def out_path(argv, cwd):
    for flag in ("-o", "--output"):
        if flag in argv:
            i = argv.index(flag)
            if i + 1 < len(argv) and argv[i + 1]:
                p = argv[i + 1]
                return p if os.path.isabs(p) else os.path.join(cwd, p)
    return None


CODE = {0: "ok", 1: "fail", 2: "bad", 3: "run", 130: "int"}


def classify(c, steps, before, after, d, subs):
    reasons = []
    expect = c["expect"]
    for k, r in enumerate(steps):
        tag = f"step {k + 1}" if len(steps) > 1 else "command"
        rc = r["rc"]
        both = r["out"] + "\n" + r["err"]
        if r["hung"] and c.get("allow_hang"):
            continue
        if r["hung"]:
            reasons.append(f"{tag}: hang (no exit within {c.get('timeout', TIMEOUT)} s)")
            continue
        if rc < 0:
            reasons.append(f"{tag}: killed by signal {-rc} (abort/crash)")
            continue
        if "panicked" in both:
            reasons.append(f"{tag}: panic")
        m = DEBUG_RE.search(both)
        if m:
            reasons.append(f"{tag}: raw internal/debug error text ({m.group(0)!r})")
        echoed = " ".join(str(x) for x in r["argv"]) + subs.get("_input_text", "")
        longs = [m for m in NUMBER_RE.findall(non_excerpt(both))
                 if len(re.sub(r"^[0.]+", "", m).replace(".", "")) > 20 and m not in echoed]
        if longs:
            reasons.append(f"{tag}: a number printed with {len(longs[0])} digits")
        # JSON may hold any Unicode raw; only C0 controls (which JSON must escape) count there
        scan = r["err"] + "\n" + (r["out"] if "--json" not in r["argv"] else "".join(C0_RE.findall(r["out"])))
        m = CTRL_RE.search(scan)
        if m:
            where = "a source excerpt" if all(
                not CTRL_RE.search(l) for l in non_excerpt(scan).splitlines()) else "a message"
            reasons.append(f"{tag}: control character U+{ord(m.group(0)):04X} printed raw in {where}")
        for raw in c.get("raw_forbidden", []):
            if raw in both:
                reasons.append(f"{tag}: the path's control characters printed raw ({raw!r})")
        want = expect[k] if k < len(expect) else {"ok", "fail", "bad", "run"}
        if isinstance(want, str):
            want = {want}
        got = CODE.get(rc, f"exit {rc}")
        if got not in want:
            reasons.append(f"{tag}: exit {rc} ({got}) where {'/'.join(sorted(want))} was due")
        if rc == 2 and c.get("located", True) and k in c.get("located_steps", [k]):
            # a refused TOML input must name the file and a line:column or the key
            fname = c.get("file")
            keyw = c.get("key")
            err = r["err"]
            if fname is not None:
                shown = os.path.basename(fname)
                if shown not in err and fname not in err and fname.encode("unicode_escape").decode() not in err:
                    reasons.append(f"{tag}: bad-input error does not name the file {shown!r}")
                elif c.get("toml", True) and not FILE_LEVEL_RE.search(err) and not LOCATION_RE.search(err) and not (
                        keyw and any(kk in err for kk in ([keyw] if isinstance(keyw, str) else keyw))):
                    reasons.append(f"{tag}: bad-input error names neither line:column nor the key")
        if rc == 2 and not r["err"].strip():
            reasons.append(f"{tag}: exit 2 with nothing on stderr")
        if rc == 0:
            if "--json" in r["argv"] and r["out"].strip() and json_nonfinite(r["out"]):
                reasons.append(f"{tag}: NaN/inf in the JSON output of a success")
            elif r["argv"][1:2] in (["summary"], ["run"], ["design"]) and \
                    NONFINITE_TEXT_RE.search(non_excerpt(r["out"])):
                reasons.append(f"{tag}: NaN/inf in the output of a success")
        # outputs: after a failure, the target is as it was; after a success it is whole
        post, pre = r["post"], r["pre"]
        op = out_path(r["argv"], d)
        if post != "n/a" and op:
            if rc not in (0, 1, 3) and pre != post and pre not in ("chr", "fifo", "dir"):
                reasons.append(f"{tag}: output {os.path.basename(op)!r} changed after a refusal "
                               f"(exit {rc}): {short_state(pre)} -> {short_state(post)}")
            if rc == 0 and isinstance(post, list):
                kind = c.get("out_kind")
                if kind and not whole(kind, op):
                    reasons.append(f"{tag}: exit 0 but the output {os.path.basename(op)!r} is not a "
                                   f"whole {kind}")
        # partial temp files left behind next to the output after a refusal
        if op and rc == 2:
            parent = os.path.dirname(op)
            if os.path.isdir(parent) and parent.startswith(d):
                for x in os.listdir(parent):
                    if re.search(r"\.(partial|tmp)$|\.[A-Za-z0-9]{6}$", x) and \
                            x.startswith(os.path.basename(op)):
                        reasons.append(f"{tag}: temporary file {x!r} left after a refusal")
    # per-case rules beyond the exit codes
    rule = c.get("rule")
    if rule:
        msg = rule(steps, d, subs)
        if msg:
            reasons.append(msg)
    # nothing outside the case folder changed
    for dev, v in before["devs"].items():
        if after["devs"].get(dev) != v:
            reasons.append(f"device node {dev} changed: {v} -> {after['devs'].get(dev)}")
    if after["sentinel"] != before["sentinel"]:
        reasons.append("a file outside the case folder (SENTINEL.txt) changed")
    if after["work"] != before["work"]:
        reasons.append(f"entries appeared outside the case folder: "
                       f"{sorted(set(after['work']) ^ set(before['work']))}")
    extra = after["cases"] - before["cases"]
    if extra:
        reasons.append(f"entries appeared beside the case folder: {sorted(extra)}")
    for p in c.get("must_not_exist", []):
        p = p.format(**subs)
        if os.path.lexists(p):
            reasons.append(f"wrote outside its folder: {p} exists")
            try:
                if os.path.isdir(p):
                    shutil.rmtree(p)
                else:
                    os.remove(p)
            except OSError:
                pass
    return reasons


def short_state(s):
    if isinstance(s, list):
        return f"{s[0]} bytes"
    return str(s)


def whole(kind, p):
    try:
        with open(p, "rb") as f:
            data = f.read()
    except OSError:
        return False
    if kind == "png":
        return data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")
    if kind == "svg":
        return b"<svg" in data[:500] and data.rstrip().endswith(b"</svg>")
    if kind == "fig":
        return whole("png", p) or whole("svg", p)
    if kind == "parquet":
        return data.startswith(b"PAR1") and data.endswith(b"PAR1")
    if kind == "mcap":
        return data.startswith(b"\x89MCAP0\r\n") and data.endswith(b"\x89MCAP0\r\n")
    if kind == "toml":
        return len(data) > 0
    return True


def short(text):
    """A scenario cut to 0.2 s with a pass criterion a 0.2-s run can meet."""
    text = re.sub(r"(?m)^duration = .*$", "duration = 0.2", text, count=1)
    return text


GOOD_STUDY_TABLE = """
[study]
name = "good"
base = "builtin:s2qt-rectangle"
keep_logs = "none"
samples = 2
vary_noise = true
[study.set]
duration = 0.2
[[axis]]
key = "sensors.latency"
values = [0.0, 0.01, 0.02]
[[axis]]
key = "controller.gains.k_r"
linspace = { start = 8.0, stop = 12.0, num = 2 }
[[axis]]
key = "sensors.noise"
values = [true, false]
"""


# ----------------------------------------------------------------------------------------
# helpers for the case generators

def wfile(d, name, data):
    p = os.path.join(d, name)
    os.makedirs(os.path.dirname(p), exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(p, mode) as f:
        f.write(data)
    return p


def mkfifo(p):
    if not os.path.lexists(p):
        os.mkfifo(p)
    return p


def study_text(study_extra="", axes=None, set_extra="", tail="", base='"builtin:s2qt-rectangle"',
               name='"h"', head=""):
    if axes is None:
        axes = '[[axis]]\nkey = "sensors.latency"\nvalues = [0.0, 0.01]\n'
    name_line = f"name = {name}\n" if name is not None else ""
    base_line = f"base = {base}\n" if base is not None else ""
    return (f"{head}[study]\n{name_line}{base_line}keep_logs = \"none\"\n{study_extra}\n"
            f"[study.set]\nduration = 0.2\n{set_extra}\n{axes}\n{tail}")


def axis(key, spec):
    return f'[[axis]]\nkey = "{key}"\n{spec}\n'


# ----------------------------------------------------------------------------------------
# surface 1: study files, sweep outputs, log folders

def gen_sweep(T):
    S = "SMQT"
    A = lambda key, spec: axis(key, spec)

    def study_case(name, text, expect, key=None, full=True, fname="study.toml", extra_steps=(),
                   extra_files=None, must_not_exist=(), rule=None):
        def setup(d, text=text):
            if extra_files:
                extra_files(d)
            wfile(d, fname, text)
        steps = [[S, "sweep", "--check", fname]]
        exp = [expect]
        if full:
            steps.append([S, "sweep", fname, "-o", "r.parquet", "--workers", "1", "-q"])
            exp.append(expect if expect != {"ok"} else {"ok", "run"})
        for st, ex in extra_steps:
            steps.append(st)
            exp.append(ex)
        T.add("1-sweep", name, setup, steps, exp, file=fname, key=key, out_kind="parquet",
              must_not_exist=list(must_not_exist), rule=rule or check_eq_sweep)

    BAD = {"bad"}
    OK = {"ok"}
    ANY_OK_BAD = {"ok", "bad"}
    # run counts
    for v in ["4611686018427387904", "9223372036854775807", "18446744073709551616", "0", "-1",
              "1e9", "\"2\"", "100001", "1.5"]:
        study_case(f"samples = {v}", study_text(f"samples = {v}"), BAD, key="study.samples",
                   full=False)
    study_case("max_runs = 0", study_text("max_runs = 0"), BAD, key="study.max_runs", full=False)
    study_case("max_runs = 2^63-1 with 10^6 x 10^6 grid", study_text(
        "max_runs = 9223372036854775807", A("sensors.latency", "linspace = { start = 0.0, stop = 0.02, num = 1000000 }")
        + A("controller.gains.k_r", "linspace = { start = 8.0, stop = 12.0, num = 1000000 }")),
        ANY_OK_BAD, key="axis", full=False, rule=None)
    T.cases[-1]["allow_hang"] = "max_runs raised on purpose to 2^63-1: a 10^12-run check is what was asked for"
    T.cases[-1]["timeout"] = 10
    study_case("grid product past 2^64", study_text("", "".join(
        A(k, "linspace = { start = 1.0, stop = 2.0, num = 100000 }") for k in
        ["controller.gains.k_r", "controller.gains.k_e", "controller.gains.k_x", "controller.gains.k_y"])),
        BAD, key="axis", full=False)
    for num in ["1000000", "9223372036854775807", "18446744073709551615", "0", "-3", "2.5",
                "\"10\"", "1e6"]:
        study_case(f"linspace num = {num}", study_text("", A(
            "sensors.latency", f"linspace = {{ start = 0.0, stop = 0.02, num = {num} }}")),
            BAD, key="num", full=False)
    # extreme axis values
    for spec, exp, key in [
        ("values = [1e308]", BAD, "sensors.latency"),
        ("values = [-1e308]", BAD, "sensors.latency"),
        ("values = [inf]", BAD, "sensors.latency"),
        ("values = [-inf]", BAD, "sensors.latency"),
        ("values = [nan]", BAD, "sensors.latency"),
        ("values = [5e-324]", OK, None),
        ("values = [2.2250738585072014e-308, 0.0]", OK, None),
        ("linspace = { start = -1e308, stop = 1e308, num = 3 }", BAD, "sensors.latency"),
        ("linspace = { start = nan, stop = 0.01, num = 2 }", BAD, "linspace"),
        ("linspace = { start = 0.0, stop = inf, num = 2 }", BAD, "linspace"),
        ("logspace = { start = 0.0, stop = 0.01, num = 3 }", BAD, "logspace"),
        ("logspace = { start = 5e-324, stop = 0.01, num = 3 }", OK, None),
        ("logspace = { start = 1e-300, stop = 1e300, num = 3 }", BAD, "sensors.latency"),
        ("uniform = [1e300, 1e300]", BAD, "uniform"),
        ("uniform = [-inf, inf]", BAD, "uniform"),
        ("uniform = [0.01, 0.0]", BAD, "uniform"),
        ("uniform = [nan, 0.01]", BAD, "uniform"),
        ("normal = [0.0, 1e308]", BAD, "normal"),
        ("normal = [0.005, 0.0]", BAD, "normal"),
        ("normal = [0.005, -1.0]", BAD, "normal"),
        ("normal = [0.005, nan]", BAD, "normal"),
        ("log_uniform = [0.0, 0.01]", BAD, "log_uniform"),
        ("log_uniform = [-1.0, 0.01]", BAD, "log_uniform"),
        ("log_uniform = [1e-300, 1e-299]", ANY_OK_BAD, "log_uniform"),
        ("values = []", BAD, "values"),
        ("values = [0.0, \"fast\"]", BAD, "values"),
        ("values = [[0.0], [1.0]]", BAD, "values"),
        ("values = [true]", BAD, "values"),
        ("values = 0.01", BAD, "values"),
        ("", BAD, "axis"),
        ("values = [0.0]\nuniform = [0.0, 0.01]", BAD, "axis"),
        ("values = [0.0]\nbogus = 1", BAD, "bogus"),
    ]:
        needs_samples = any(x in spec for x in ("uniform", "normal", "log_uniform"))
        extra = "samples = 2" if needs_samples and "bogus" not in spec else ""
        study_case(f"axis sensors.latency: {spec.replace(chr(10), '; ') or '(no value key)'}",
                   study_text(extra, A("sensors.latency", spec)), exp, key=key)
    study_case("random axis without samples", study_text("", A("sensors.latency", "uniform = [0.0, 0.01]")),
               BAD, key="samples")
    # names and log folders
    outside = os.path.join(T.work, "ESCAPED")
    for nm, exp in [('"../escape"', BAD), ('".."', BAD), ('"/tmp/abs-name"', BAD), ('"a/b"', BAD),
                    ('"a\\\\b"', BAD), ('"\\u001b[31mred"', BAD), ('"line\\nbreak"', BAD),
                    ('"\\u202eevil"', ANY_OK_BAD), ('""', BAD), ('"' + "n" * 300 + '"', BAD),
                    ('"."', BAD), ('"nul\\u0000byte"', BAD), ("42", BAD), ('"ok-name"', OK)]:
        study_case(f"study.name = {nm[:40]}", study_text("keep_logs = \"all\"", name=nm).replace(
            'keep_logs = "none"\n', "", 1), exp, key="study.name",
            must_not_exist=[os.path.join(T.cases_dir, "escape"), os.path.join(T.cases_dir, "escape-logs"),
                            "/tmp/abs-name", "/tmp/abs-name-logs"])
    for ld, exp in [(f'"{outside}"', BAD), ('"../ESCAPED2"', BAD), ('"logs/../../ESCAPED3"', BAD),
                    ('"/dev/null"', BAD), ('"a\\u0000b"', BAD), ('"\\u001b]0;x\\u0007"', ANY_OK_BAD),
                    ('""', BAD), ('"logs/ok"', OK), ("1", BAD)]:
        study_case(f"study.log_dir = {ld[:40]}", study_text(f"log_dir = {ld}\nkeep_logs = \"all\"").replace(
            'keep_logs = "none"\n', "", 1), exp, key="study.log_dir",
            must_not_exist=[outside, os.path.join(T.cases_dir, "ESCAPED2"),
                            os.path.join(T.cases_dir, "ESCAPED3")])
    # unknown keys, wrong types, duplicates
    for extra, key in [("sampels = 2", "sampels"), ("seed = -1", "study.seed"),
                       ("seed = 18446744073709551616", "study.seed"), ("seed = 1.5", "study.seed"),
                       ("seed = \"1\"", "study.seed"), ("metrics = \"tip_rms\"", "study.metrics"),
                       ("metrics = [\"tip_rmss\"]", "study.metrics"), ("metrics = []", "study.metrics"),
                       ("metrics = [\"tip_rms\", \"tip_rms\"]", "study.metrics"),
                       ("keep_logs = \"some\"", "keep_logs"), ("vary_noise = \"yes\"", "vary_noise"),
                       ("batch_rows = 0", "batch_rows"), ("batch_rows = 18446744073709551615", "batch_rows"),
                       ("description = 5", "description")]:
        t = study_text(extra)
        if extra.startswith("keep_logs"):
            t = t.replace('keep_logs = "none"\n', "", 1)
        study_case(f"[study] {extra}", t, {"bad"} if "metrics = [\"tip_rms\", \"tip_rms\"]" not in extra
                   and "batch_rows = 1844" not in extra else ANY_OK_BAD, key=key)
    study_case("duplicate axis key", study_text("", A("sensors.latency", "values = [0.0]") * 2),
               BAD, key="axis")
    study_case("duplicate axis via [*] and [0]", study_text("", A("model.attachments[*].phi_deg", "values = [60.0]")
               + A("model.attachments[0].phi_deg", "values = [50.0]")), ANY_OK_BAD, key="axis")
    study_case("duplicate key in one table (TOML)", study_text("", '[[axis]]\nkey = "sensors.latency"\nkey = "sensors.rate"\nvalues = [0.0]\n'),
               BAD, key="key")
    for key, spec, exp in [
        ("sensors.nope", "values = [1.0]", BAD), ("nope", "values = [1.0]", BAD),
        ("model.attachments[9].phi_deg", "values = [60.0]", BAD),
        ("model.attachments[-1].phi_deg", "values = [60.0]", BAD),
        ("model.attachments[18446744073709551616].phi_deg", "values = [60.0]", BAD),
        ("reference.centre[3]", "values = [1.0]", BAD), ("", "values = [1.0]", BAD),
        ("sensors..latency", "values = [0.0]", BAD), ("sensors.latency.x", "values = [0.0]", BAD),
        ("seed", "values = [-1]", BAD), ("seed", "values = [1.5]", BAD),
        ("seed", "values = [18446744073709551615]", ANY_OK_BAD),
        ("seed", "values = [0, 1]", OK),
        ("rates.control", "values = [0.0]", BAD), ("rates.physics", "values = [1e300]", BAD),
        ("model.gravity", "values = [0.0]", BAD), ("model.gravity", "values = [1e300]", BAD),
        ("model.tool.mass", "values = [1e308]", BAD), ("model.tool.mass", "values = [-1.0]", BAD),
        ("duration", "values = [1e300]", BAD), ("duration", "values = [0.0]", BAD),
        ("engine", "values = [\"warp\"]", BAD), ("engine", "values = [\"reduced\", \"rapier\"]", OK),
        ("sensors.noise", "values = [1]", BAD), ("sensors.position_std", "values = [1e300]", BAD),
        ("disturbances.wind.steady", "values = [[1e300, 0, 0]]", BAD),
        ("disturbances.wind.steady[0]", "values = [2000.0]", BAD),
        ("model.attachments", "values = [[]]", BAD),
        ("max_duration", "values = [1e-9]", BAD),
        ("mismatch.tool_mass_scale", "values = [0.0]", BAD),
        ("mismatch.tool_mass_scale", "values = [1.1]", OK),
        ("controller.gains.k_r", "values = [1e308]", BAD),
    ]:
        study_case(f"axis key {key!r}: {spec}", study_text("", A(key, spec)), exp,
                   key=key if key else "axis")
    # the combination invalid only together: a row, not the end of the study
    study_case("combination invalid together (rate x control)", study_text("", A(
        "rates.physics", "values = [1000.0, 300.0]") + A("rates.control", "values = [200.0, 100.0]")),
        ANY_OK_BAD, key="rates")
    # set / pass tables
    study_case("[study.set] unknown key", study_text(set_extra="bogus_key = 1"), BAD, key="bogus_key")
    study_case("[study.set] duration = nan", study_text().replace("duration = 0.2", "duration = nan"), BAD, key="duration")
    study_case("[study.set] duration = 1e300", study_text().replace("duration = 0.2", "duration = 1e300"), BAD, key="duration")
    study_case("[study.pass] unknown key", study_text(tail="[study.pass]\nmax_tip_rmss = 0.1\n"),
               BAD, key="max_tip_rmss")
    study_case("[study.pass] max_tip_rms = -1", study_text(tail="[study.pass]\nmax_tip_rms = -1.0\n"),
               BAD, key="max_tip_rms")
    study_case("[study.pass] max_tip_rms = nan", study_text(tail="[study.pass]\nmax_tip_rms = nan\n"),
               BAD, key="max_tip_rms")
    study_case("unknown top-level table", study_text(tail="[studdy]\nx = 1\n"), BAD, key="studdy")
    study_case("no [study] table", axis("sensors.latency", "values = [0.0]"), BAD, key="study")
    study_case("empty study file", "", BAD, key="study")
    study_case("binary study file", "\x00\x01\x02garbage\xff", BAD, key="study")
    study_case("TOML syntax error", study_text() + "\n[[axis]\n", BAD, key="axis")
    study_case("raw ESC in a study string", study_text(name='"x\x1b[2Jy"'), BAD, key="study.name")
    # base files
    study_case("base missing", study_text(base='"missing.toml"'), BAD, key="study.base")
    study_case("base a directory", study_text(base='"."'), BAD, key="study.base")
    study_case("base /dev/zero", study_text(base='"/dev/zero"'), BAD, key="study.base")
    study_case("base a FIFO with no writer", study_text(base='"fifo.toml"'), BAD, key="study.base",
               extra_files=lambda d: mkfifo(os.path.join(d, "fifo.toml")))
    study_case("base builtin:nope", study_text(base='"builtin:nope"'), BAD, key="study.base")
    study_case("base empty string", study_text(base='""'), BAD, key="study.base")
    study_case("base absent", study_text(base=None), BAD, key="base")
    study_case("base is the study itself", study_text(base='"study.toml"'), BAD, key="study.base")
    study_case("base a bad scenario", study_text(base='"bad.toml"'), BAD, key="study.base",
               extra_files=lambda d: wfile(d, "bad.toml", "duration = -1\n[model]\npreset = \"s3qt\"\n"))
    study_case("base a design file", study_text(base='"design.toml"'), BAD, key="study.base",
               extra_files=lambda d: wfile(d, "design.toml", T.design))
    study_case("base ../../ outside", study_text(base='"../../../../etc/passwd"'), BAD, key="study.base")

    # output places (study valid)
    good = study_text()
    def out_case(name, oargs, exp, prep=None, extra_rule=None, args=()):
        def setup(d):
            wfile(d, "study.toml", good)
            if prep:
                return prep(d)
        T.add("1-sweep", name, setup,
              [[S, "sweep", "--check", "study.toml", *oargs, *args],
               [S, "sweep", "study.toml", *oargs, "--workers", "1", "-q", *args]],
              [exp | ({"ok"} if name in ("-o /dev/full", "-o /proc/version (unwritable file)") else set()),
               exp], file=None, toml=False, out_kind="parquet",
              rule=extra_rule)
    out_case("-o an existing folder", ["-o", "outdir"], {"bad"}, lambda d: os.makedirs(os.path.join(d, "outdir")))
    out_case("-o newdir/", ["-o", "newdir/"], {"bad"})
    out_case("-o newdir/. ", ["-o", "newdir/."], {"bad"})
    out_case("-o missing/sub/r.parquet", ["-o", "missing/sub/r.parquet"], {"ok", "bad"})
    out_case("-o under a regular file", ["-o", "afile/r.parquet"], {"bad"}, lambda d: wfile(d, "afile", "x"))
    out_case("-o in a read-only folder (root: chmod 555)", ["-o", "ro/r.parquet"], {"ok", "bad"},
             lambda d: (os.makedirs(os.path.join(d, "ro")), os.chmod(os.path.join(d, "ro"), 0o555)))
    out_case("-o /proc/version (unwritable file)", ["-o", "/proc/version"], {"bad", "run"})
    out_case("-o /dev/null", ["-o", "/dev/null"], {"ok"})
    out_case("-o /dev/full", ["-o", "/dev/full"], {"run", "bad"})
    out_case("-o a FIFO without reader", ["-o", "f.parquet"], {"bad"}, lambda d: mkfifo(os.path.join(d, "f.parquet")))
    out_case("-o a symlink to /dev/null", ["-o", "ln.parquet"], {"ok"},
             lambda d: os.symlink("/dev/null", os.path.join(d, "ln.parquet")))
    out_case("-o a dangling symlink", ["-o", "dl.parquet"], {"ok", "bad"},
             lambda d: os.symlink(os.path.join(d, "nowhere", "x"), os.path.join(d, "dl.parquet")))
    out_case("-o empty string", ["-o", ""], {"bad"})
    out_case("-o the study file itself", ["-o", "study.toml"], {"ok", "bad"})
    out_case("-o name with ESC and newline", ["-o", "r\x1b[31m\nx.parquet"], {"ok"})
    out_case("-o 300-byte name", ["-o", "p" * 300 + ".parquet"], {"bad"})
    out_case("-o 5000-byte path", ["-o", "/".join(["q" * 200] * 25) + "/r.parquet"], {"bad"})
    out_case("--workers 0", ["-o", "r.parquet", "--workers", "0"], {"bad"})
    out_case("--workers 100000", ["-o", "r.parquet"], {"ok", "bad"}, args=("--workers", "100000"))
    out_case("--workers -1", ["-o", "r.parquet", "--workers", "-1"], {"bad"})
    out_case("--keep-logs bogus", ["-o", "r.parquet", "--keep-logs", "bogus"], {"bad"})
    for ld, exp, prep in [
        ("/dev/null", {"bad"}, None), ("lfifo", {"bad"}, lambda d: mkfifo(os.path.join(d, "lfifo"))),
        ("afile", {"bad"}, lambda d: wfile(d, "afile", "x")),
        ("afile/sub", {"bad"}, lambda d: wfile(d, "afile", "x")),
        ("", {"bad"}, None), ("/proc/self", {"bad"}, None),
        ("logs\x1b[2Jhere", {"ok"}, None), ("deep/a/b/c", {"ok"}, None),
        ("/dev/null/sub", {"bad"}, None),
    ]:
        out_case(f"--log-dir {ld!r} (keep all)", ["-o", "r.parquet", "--keep-logs", "all", "--log-dir", ld],
                 exp, prep)


def check_eq_sweep(steps, d, subs):
    if len(steps) >= 2 and steps[0]["rc"] is not None and steps[1]["rc"] is not None:
        a, b = steps[0]["rc"], steps[1]["rc"]
        if a == 0 and b == 2:
            return "sweep --check accepted (0) what sweep then refused (2)"
        if a == 2 and b == 0:
            return "sweep --check refused (2) what sweep then ran (0)"
    return None


# ----------------------------------------------------------------------------------------
# surface 2: sweep-plot

def gen_sweep_plot(T):
    S = "SMQT"

    def tcase(name, make, args, exp, rule=None, out="p.png", kind="fig"):
        def setup(d):
            r = make(d) if make else None
            return r if isinstance(r, dict) else None
        argv = [S, "sweep-plot", "t.parquet", "-o", out, *args]
        T.add("2-sweep-plot", name, setup, [argv], [exp], file=None, toml=False, out_kind=kind,
              rule=rule)

    def copy_table(mutate=None):
        def make(d):
            with open(T.table, "rb") as f:
                data = bytearray(f.read())
            if mutate:
                data = mutate(data)
            wfile(d, "t.parquet", bytes(data))
        return make

    X = ["--x", "sensors.latency", "--metric", "tip_rms"]
    XY = ["--x", "sensors.latency", "--y", "controller.gains.k_r", "--metric", "tip_rms"]
    BAD, OK = {"bad"}, {"ok"}
    tcase("good table, one axis", copy_table(), X, OK)
    tcase("good table, heatmap", copy_table(), XY, OK)
    tcase("good table, --metric pass", copy_table(), ["--x", "sensors.latency", "--metric", "pass"], OK)
    tcase("--x a bool axis", copy_table(), ["--x", "sensors.noise", "--metric", "tip_rms"], {"ok", "bad"})
    tcase("--x = --y", copy_table(), ["--x", "sensors.latency", "--y", "sensors.latency", "--metric", "tip_rms"], {"ok", "bad"})
    for col in ["run", "seed", "outcome", "message", "log_path", "pass", "wall_time", "tip_rms"]:
        tcase(f"--x {col} (not an axis)", copy_table(), ["--x", col, "--metric", "tip_rms"], {"ok", "bad"})
    for met in ["nope", "outcome", "message", "sensors.latency", "run", "", "TIP_RMS", "log_path"]:
        tcase(f"--metric {met!r}", copy_table(), ["--x", "sensors.latency", "--metric", met],
              {"ok", "bad"} if met in ("sensors.latency", "run") else BAD)
    for x in ["", "nope\x1b[31m", "a\nb", "\u202eycnetal.srosnes", "x" * 5000]:
        tcase(f"--x odd name {x[:12]!r}", copy_table(), ["--x", x, "--metric", "tip_rms"], BAD)
    tcase("--y missing column", copy_table(), ["--x", "sensors.latency", "--y", "nope", "--metric", "tip_rms"], BAD)
    # outputs
    tcase("-o in a missing folder", copy_table(), X, {"ok", "bad"}, out="nodir/p.png")
    tcase("-o unknown extension .jpg", copy_table(), X, BAD, out="p.jpg")
    tcase("-o no extension", copy_table(), X, BAD, out="p")
    tcase("-o a folder", lambda d: (copy_table()(d), os.makedirs(os.path.join(d, "pdir"))), X, BAD, out="pdir")
    tcase("-o newdir/", copy_table(), X, BAD, out="newdir/")
    tcase("-o /dev/null", copy_table(), X, {"ok", "bad"}, out="/dev/null")
    tcase("-o FIFO without reader", lambda d: (copy_table()(d), mkfifo(os.path.join(d, "f.png"))), X, BAD, out="f.png")
    tcase("-o .svg", copy_table(), XY, OK, out="p.svg")
    tcase("-o under a file", lambda d: (copy_table()(d), wfile(d, "afile", "x")), X, BAD, out="afile/p.png")
    # damaged tables
    size = os.path.getsize(T.table)
    for off in [0, 3, 4, 100, size // 4, size // 2, size - 12, size - 8, size - 5, size - 1]:
        tcase(f"table truncated at {off} of {size}", copy_table(lambda b, off=off: b[:off]), X, BAD)
    rng = random.Random(7)
    for frac in [0.02, 0.1, 0.3, 0.5, 0.7, 0.9, 0.97]:
        def flip(b, frac=frac):
            i = int(len(b) * frac)
            b[i] ^= 0xFF
            return b
        tcase(f"table byte flipped at {frac:.0%}", copy_table(flip), X, {"ok", "bad"},
              rule=judge_flip)
    def footer_len(b):
        n = struct.unpack("<I", bytes(b[-8:-4]))[0]
        b[-8:-4] = struct.pack("<I", n * 1000 + 7)
        return b
    tcase("table footer length huge", copy_table(footer_len), X, BAD)
    def footer_len_zero(b):
        b[-8:-4] = b"\0\0\0\0"
        return b
    tcase("table footer length 0", copy_table(footer_len_zero), X, BAD)
    def zero_footer(b):
        n = struct.unpack("<I", bytes(b[-8:-4]))[0]
        for i in range(len(b) - 8 - n, len(b) - 8):
            b[i] = 0
        return b
    tcase("table footer zeroed", copy_table(zero_footer), X, BAD)
    tcase("table + appended garbage", copy_table(lambda b: b + b"garbage" * 10), X, BAD)
    tcase("two tables concatenated", copy_table(lambda b: b + b), X, {"ok", "bad"})
    tcase("empty table file", lambda d: wfile(d, "t.parquet", b""), X, BAD)
    tcase("random bytes", lambda d: wfile(d, "t.parquet", bytes(rng.randrange(256) for _ in range(5000))), X, BAD)
    tcase("PAR1 + random + PAR1", lambda d: wfile(d, "t.parquet", b"PAR1" + bytes(rng.randrange(256) for _ in range(3000)) + b"\x10\0\0\0PAR1"), X, BAD)
    tcase("a TOML file", lambda d: wfile(d, "t.parquet", GOOD_STUDY_TABLE), X, BAD)
    tcase("an MCAP log", lambda d: shutil.copy(T.logs["rect"], os.path.join(d, "t.parquet")), X, BAD)
    tcase("a directory", lambda d: os.makedirs(os.path.join(d, "t.parquet")), X, BAD)
    tcase("/dev/zero", lambda d: os.symlink("/dev/zero", os.path.join(d, "t.parquet")), X, BAD)
    tcase("a FIFO without writer", lambda d: mkfifo(os.path.join(d, "t.parquet")), X, BAD)
    tcase("missing table", None, X, BAD)
    # odd but real tables, made by smqt sweep itself
    def swept(axes, extra=""):
        def make(d):
            wfile(d, "s.toml", study_text(extra, axes))
            r = subprocess.run([T.smqt, "sweep", "s.toml", "-o", "t.parquet", "--workers", "1", "-q"],
                               cwd=d, capture_output=True, timeout=TIMEOUT)
            if not os.path.exists(os.path.join(d, "t.parquet")):
                raise RuntimeError("sweep made no table: " + r.stderr.decode()[:300])
        return make
    tcase("table of one row", swept(axis("sensors.latency", "values = [0.0]")), X, {"ok", "bad"})
    tcase("string axis", swept(axis("allocator.kind", 'values = ["realtime", "clarabel"]')),
          ["--x", "allocator.kind", "--metric", "tip_rms"], {"ok", "bad"})
    tcase("array axis", swept(axis("reference.centre", "values = [[0.0, 0.0, -1.5], [0.1, 0.0, -1.5]]")),
          ["--x", "reference.centre", "--metric", "tip_rms"], {"ok", "bad"})
    tcase("subnormal-width axis", swept(axis("sensors.latency", "values = [0.0, 5e-324, 1e-323]")), X, OK)
    tcase("axis 1e16 .. 1e16+4", swept(axis("controller.gains.k_r", "values = [1e16, 1.0000000000000002e16, 1.0000000000000004e16]")),
          ["--x", "controller.gains.k_r", "--metric", "tip_rms"], {"ok", "bad"})
    tcase("error rows (latency x attitude rate invalid together)", swept(axis("sensors.latency", "values = [0.0, 0.15]") + axis("rates.attitude", "values = [500.0, 1000.0]")),
          ["--x", "sensors.latency", "--y", "rates.attitude", "--metric", "tip_rms"], {"ok", "bad"})
    tcase("failing rows (2-m tip offset)", swept(axis("initial.tip_offset", "values = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]")),
          ["--x", "initial.tip_offset", "--metric", "tip_rms"], {"ok", "bad"})
    tcase("column name with ESC (axis key)", swept(axis("sensors.latency", "values = [0.0, 0.01]")),
          ["--x", "sensors.latency\x1b", "--metric", "tip_rms"], BAD)


def judge_flip(steps, d, subs):
    """A flipped byte in a Parquet data page (no page CRC) may read as other numbers: exit 0 is
    accepted only if the figure is whole."""
    r = steps[0]
    if r["rc"] == 0 and not whole("fig", os.path.join(d, "p.png")):
        return "exit 0 on a damaged table but no whole figure"
    return None


# ----------------------------------------------------------------------------------------
# surface 3: flight files

FLIGHT = """[flight]
rate_hz = 200
ramp_s = 0.5
mission_s = 2.0
warmup_s = 1.2
preflight_timeout_s = 1.0
[scenario]
builtin = "s2qt-rectangle"
[mocap]
url = "udp://127.0.0.1:39117"
system_id = 200
[safety]
max_tip_error = 0.3
max_tilt_deg = 45
geofence_min = [-3, -3, -3]
geofence_max = [3, 3, 0.5]
mocap_timeout_s = 0.3
link_timeout_s = 0.5
heartbeat_timeout_s = 3.5
[[vehicles]]
system_id = 1
url = "udp://127.0.0.1:47813"
thrust_curve = { kind = "scenario" }
[[vehicles]]
system_id = 2
url = "udp://127.0.0.1:52904"
thrust_curve = { kind = "scenario" }
"""


def gen_fly(T):
    S = "SMQT"
    BAD, OK = {"bad"}, {"ok"}

    def fcase(name, text, exp, key=None, prep=None, fname="flight.toml", toml=True):
        def setup(d):
            if prep:
                prep(d)
            if text is not None:
                wfile(d, fname, text)
        T.add("3-fly", name, setup, [[S, "fly", "--check", fname]], [exp], file=fname, key=key,
              toml=toml)

    def sub(old, new, count=1):
        assert old in FLIGHT, old
        return FLIGHT.replace(old, new, count)

    fcase("the good flight file", FLIGHT, OK)
    fl = lambda k, v: set_key(FLIGHT, "flight", k, v)
    for v in ["200", "245", "0", "256", "-1", "1.5", '"245"', "1", "2"]:
        fcase(f"flight.system_id = {v}", fl("system_id", v),
              OK if v in ("245",) else BAD, key="system_id")
    for v in ["1", "0", "256", "-1", "65536", '"1"', "200"]:
        fcase(f"vehicles[1].system_id = {v}", sub("system_id = 2\n", f"system_id = {v}\n"), BAD,
              key="vehicles[1].system_id")
    fcase("mocap.system_id = 0", sub("system_id = 200", "system_id = 0"), BAD, key="mocap.system_id")
    fcase("mocap.system_id = 1 (a vehicle's)", sub("system_id = 200", "system_id = 1"), BAD, key="mocap.system_id")
    for url, exp in [("udp://127.0.0.1:0", BAD), ("udp://127.0.0.1:65536", BAD), ("udp://127.0.0.1:-1", BAD),
                     ("udp://127.0.0.1:99999999999999999999", BAD),
                     ("udp://255.255.255.255:14550", BAD), ("udp://224.0.0.1:14550", BAD),
                     ("udp://239.255.255.250:1900", BAD), ("udp://0.0.0.0:14550", BAD),
                     ("udp://[::]:14550", BAD), ("udp://[ff02::1]:14550", BAD), ("udp://[::1]:14550", {"ok", "bad"}),
                     ("udp://127.0.0.1", BAD), ("udp://:14550", BAD), ("udp://localhost:14550", {"ok", "bad"}),
                     ("udp://no.such.host.invalid:14550", BAD), ("tcp://127.0.0.1:5760", {"ok", "bad"}),
                     ("http://127.0.0.1:80", BAD), ("", BAD), ("udp://127.0.0.1:14550/path?x=1", BAD),
                     ("udp://10.0.0.255:14550", {"ok", "bad"}),
                     ("udp://127.0.0.1:52904", {"ok", "bad"}),
                     ("serial:///dev/ttyUSB0:0", BAD), ("serial:///dev/ttyUSB0:-1", BAD),
                     ("serial:///dev/ttyUSB0:99999999999", BAD), ("serial:///dev/ttyUSB0:12000001", BAD),
                     ("serial:///dev/zero:115200", BAD), ("serial:///dev/null:115200", BAD),
                     ("serial://:115200", BAD), ("serial:///nonexistent/tty:115200", BAD),
                     ("udp://127.0.0.1:1\u001b[2J", BAD), ("udp://" + "a" * 100000 + ":1", BAD)]:
        fcase(f"mocap.url = {url[:50]!r}", sub("udp://127.0.0.1:39117", url.replace('"', '\\"')),
              exp, key="mocap.url")
        if url.startswith("serial:") and url.endswith(":115200"):
            # the flight itself (serial only: nothing goes on the network): check = fly
            T.cases[-1]["steps"].append([S, "fly", "flight.toml", "--no-log"])
            T.cases[-1]["expect"].append({"bad", "run"})
            T.cases[-1]["rule"] = check_equals_fly
    fcase("vehicle url = mocap url", sub("udp://127.0.0.1:47813", "udp://127.0.0.1:39117"), {"ok", "bad"}, key="url")
    fcase("safety.heartbeat_timeout_s = 1e308", set_key(FLIGHT, "safety", "heartbeat_timeout_s", "1e308"), BAD,
          key="heartbeat_timeout_s")
    for k, v, key in [("mission_s", "1e308", "mission_s"), ("mission_s", "nan", "mission_s"),
                      ("mission_s", "inf", "mission_s"), ("mission_s", "-1.0", "mission_s"),
                      ("mission_s", "0.0", "mission_s"), ("mission_s", "3601.0", "mission_s"),
                      ("preflight_timeout_s", "1e308", "preflight_timeout_s"),
                      ("preflight_timeout_s", "nan", "preflight_timeout_s"),
                      ("preflight_timeout_s", "-1.0", "preflight_timeout_s"),
                      ("command_timeout_s", "inf", "command_timeout_s"), ("command_attempts", "0", "command_attempts"),
                      ("command_attempts", "18446744073709551615", "command_attempts"),
                      ("state_timeout_s", "nan", "state_timeout_s"),
                      ("land_timeout_s", "1e308", "land_timeout_s"), ("land_timeout_s", "601.0", "land_timeout_s"),
                      ("rate_hz", "0", "rate_hz"), ("rate_hz", "99", "rate_hz"), ("rate_hz", "1001", "rate_hz"),
                      ("rate_hz", "nan", "rate_hz"), ("rate_hz", '"200"', "rate_hz"),
                      ("ramp_s", "-1.0", "ramp_s"), ("ramp_s", "nan", "ramp_s"), ("ramp_s", "1e308", "ramp_s"),
                      ("warmup_s", "0.5", "warmup_s"), ("warmup_s", "inf", "warmup_s"),
                      ("attitude_rate_hz", "-1", "attitude_rate_hz"), ("attitude_rate_hz", "1e9", "attitude_rate_hz"),
                      ("bogus_key", "1", "bogus_key")]:
        fcase(f"flight.{k} = {v}", fl(k, v), BAD, key=key)
    sf = lambda k, v: set_key(FLIGHT, "safety", k, v)
    for k, v in [("mocap_timeout_s", "1e308"), ("mocap_timeout_s", "nan"), ("mocap_timeout_s", "-1.0"),
                 ("mocap_timeout_s", "0.0"), ("link_timeout_s", "inf"), ("heartbeat_timeout_s", "0.5"),
                 ("heartbeat_timeout_s", "11.0"), ("max_tip_error", "-0.3"), ("max_tip_error", "nan"),
                 ("max_tilt_deg", "1000.0"), ("max_tilt_deg", "nan"), ("geofence_min", "[3, 3, 3]"),
                 ("geofence_min", "[nan, 0, 0]"), ("geofence_max", "[1e308, 1e308, inf]"),
                 ("geofence_min", "[0, 0]"), ("min_battery_v", "-1.0"), ("min_battery_v", "1e308"),
                 ("bogus", "true")]:
        fcase(f"safety.{k} = {v}", sf(k, v), BAD, key=k)
    # sections and structure
    fcase("no [mocap]", del_section(FLIGHT, "mocap"), BAD, key="mocap")
    fcase("no [scenario]", del_section(FLIGHT, "scenario"), BAD, key="scenario")
    fcase("no [[vehicles]]", FLIGHT.split("[[vehicles]]")[0], BAD, key="vehicles")
    fcase("no [flight] (defaults)", del_section(FLIGHT, "flight"), {"ok", "bad"}, key="flight")
    fcase("no [safety] (defaults)", del_section(FLIGHT, "safety"), OK)
    fcase("one vehicle for two quadrotors", FLIGHT.rsplit("[[vehicles]]", 1)[0], BAD, key="vehicles")
    fcase("three vehicles for two quadrotors", FLIGHT + '[[vehicles]]\nsystem_id = 3\nurl = "udp://127.0.0.1:52905"\nthrust_curve = { kind = "scenario" }\n',
          BAD, key="vehicles")
    fcase("unknown top-level table", FLIGHT + "[ground]\nx = 1\n", BAD, key="ground")
    fcase("vehicles unknown key", sub("thrust_curve = { kind = \"scenario\" }\n", "thrust_curve = { kind = \"scenario\" }\ncolour = \"red\"\n"), BAD, key="colour")
    fcase("thrust_curve kind unknown", sub('kind = "scenario"', 'kind = "magic"'), BAD, key="thrust_curve")
    fcase("thrust_curve missing", sub('thrust_curve = { kind = "scenario" }\n', ""), {"ok", "bad"}, key="thrust_curve")
    fcase("autopilot betaflight", sub("system_id = 1\n", 'system_id = 1\nautopilot = "betaflight"\n'), BAD, key="autopilot")
    fcase("component_id 0", sub("system_id = 1\n", "system_id = 1\ncomponent_id = 0\n"), {"ok", "bad"}, key="component_id")
    fcase("component_id 256", sub("system_id = 1\n", "system_id = 1\ncomponent_id = 256\n"), BAD, key="component_id")
    # the key file
    kf = lambda v: fl("signing_key_file", v)
    fcase("signing key on /dev/zero", kf('"/dev/zero"'), BAD, key="signing_key_file")
    fcase("signing key missing", kf('"nokey"'), BAD, key="signing_key_file")
    fcase("signing key a directory", kf('"."'), BAD, key="signing_key_file")
    fcase("signing key a FIFO without writer", kf('"kfifo"'), BAD, key="signing_key_file",
          prep=lambda d: mkfifo(os.path.join(d, "kfifo")))
    fcase("signing key 31 bytes", kf('"k31"'), BAD, key="signing_key_file", prep=lambda d: wfile(d, "k31", b"k" * 31))
    fcase("signing key 64 non-hex chars", kf('"k64"'), BAD, key="signing_key_file", prep=lambda d: wfile(d, "k64", "z" * 64))
    fcase("signing key 32 raw bytes", kf('"k32"'), OK, prep=lambda d: wfile(d, "k32", bytes(range(32))))
    fcase("signing key 64 hex + newline", kf('"kh"'), OK, prep=lambda d: wfile(d, "kh", "ab" * 32 + "\n"))
    fcase("signing key all zero (32 bytes)", kf('"k0"'), {"ok", "bad"}, prep=lambda d: wfile(d, "k0", b"\0" * 32))
    fcase("signing key 1 MB", kf('"kbig"'), BAD, key="signing_key_file", prep=lambda d: wfile(d, "kbig", b"a" * 1000000))
    # the scenario it names
    sc = lambda v: FLIGHT.replace('builtin = "s2qt-rectangle"', v)
    fcase("scenario file missing", sc('file = "nope.toml"'), BAD, key="scenario")
    fcase("scenario file a directory", sc('file = "."'), BAD, key="scenario")
    fcase("scenario file /dev/zero", sc('file = "/dev/zero"'), BAD, key="scenario")
    fcase("scenario bad (duration -1)", sc('file = "s.toml"'), BAD, key="s.toml",
          prep=lambda d: wfile(d, "s.toml", T.rect.replace("duration = 0.2", "duration = -1.0")))
    fcase("scenario a 3-quadrotor one with 2 vehicles", sc('file = "s.toml"'), BAD, key="vehicles",
          prep=lambda d: wfile(d, "s.toml", T.pose))
    fcase("scenario builtin unknown", sc('builtin = "nope"'), BAD, key="scenario")
    fcase("scenario builtin and file", sc('builtin = "s2qt-rectangle"\nfile = "x.toml"'), BAD, key="scenario")
    fcase("scenario empty table", sc(""), BAD, key="scenario")
    fcase("scenario file with ESC in name", sc('file = "a\\u001b[2Jb.toml"'), BAD, key="scenario")
    # the file itself
    fcase("flight file missing", None, BAD, toml=False)
    fcase("flight file /dev/zero", None, BAD, fname="/dev/zero", toml=False)
    fcase("flight file a directory", None, BAD, fname=".", toml=False)
    fcase("flight file a FIFO without writer", None, BAD, fname="ff.toml", toml=False,
          prep=lambda d: mkfifo(os.path.join(d, "ff.toml")))
    fcase("flight file empty", "", BAD, key="flight")
    fcase("flight file binary", "\x00\xff\xfe" * 100, BAD, key="flight")
    fcase("flight file huge string (10 MB description)", FLIGHT.replace("[flight]\n", '[flight]\ndescription = "' + "x" * 10_000_000 + '"\n'),
          BAD, key="description")
    fcase("flight file 20 MB (over the input bound)", FLIGHT + "#" * 20_000_000 + "\n", BAD, toml=False)
    fcase("a scenario given as a flight file", T.rect, BAD, key="flight")
    fcase("raw ESC in a flight string", sub("udp://127.0.0.1:39117", "udp://127.0.0.1:39117\x1b[2J"), BAD, key="mocap.url")
    # a handful of real tries against ports nobody listens on (short preflight timeout)
    for name, text, args in [
        ("fly (not --check) to dead ports", FLIGHT, ["--no-log"]),
        ("fly to dead ports, -o log", FLIGHT, ["-o", "flight.mcap"]),
        ("fly to dead ports, --json", FLIGHT, ["--no-log", "--json"]),
        ("fly bad file (not --check): port 0", sub("udp://127.0.0.1:39117", "udp://127.0.0.1:0"), ["--no-log"]),
        ("fly -o a folder", FLIGHT, ["-o", "."]),
        ("fly -o newdir/", FLIGHT, ["-o", "newdir/"]),
    ]:
        def setup(d, text=text):
            wfile(d, "flight.toml", text)
        exp = {"bad"} if ("port 0" in name or "folder" in name or "newdir" in name) else {"run", "bad"}
        T.add("3-fly", name, setup, [[S, "fly", "flight.toml", *args]], [exp],
              file=None if ("folder" in name or "newdir" in name) else "flight.toml", toml=False,
              key="url", timeout=25, out_kind="mcap", rule=fly_dead_rule)


def fly_dead_rule(steps, d, subs):
    r = steps[0]
    if r["rc"] is not None and r["secs"] > 20:
        return f"took {r['secs']} s against silent links with a 1-s preflight timeout"
    return None


# ----------------------------------------------------------------------------------------
# surface 4: damaged logs

def mcap_records(b):
    """(opcode, start, length) of every record after the leading magic."""
    out, i = [], 8
    while i + 9 <= len(b):
        op = b[i]
        n = struct.unpack("<Q", b[i + 1:i + 9])[0]
        out.append((op, i, n))
        if op == 0x02 or i + 9 + n > len(b):
            break
        i += 9 + n
    return out


def gen_logs(T):
    S = "SMQT"
    inputs = []  # (name, maker(d) writing d/in.mcap, whole?)

    def from_log(which, mutate):
        def make(d):
            with open(T.logs[which], "rb") as f:
                b = bytearray(f.read())
            wfile(d, "in.mcap", bytes(mutate(b)))
        return make

    b = open(T.logs["rect"], "rb").read()
    recs = mcap_records(b)
    size = len(b)
    first = lambda op: next(r for r in recs if r[0] == op)
    last = lambda op: [r for r in recs if r[0] == op][-1]
    chunks = [r for r in recs if r[0] == 0x06]
    data_end = first(0x0F)
    footer = first(0x02)
    inputs.append(("whole log (baseline)", from_log("rect", lambda b: b), True))
    data_complete = data_end[1]  # a cut at or after here loses no message
    inputs.append(("whole S3QT log (baseline, pass failed)", from_log("pose", lambda b: b), True))
    for off in [0, 1, 7, 8, 9, 30, 100, 1000, chunks[0][1] + 9 + chunks[0][2] // 2,
                chunks[-1][1], chunks[-1][1] + 200, size // 2, int(size * 0.75),
                data_end[1], data_end[1] + 13, footer[1], size - 8, size - 1]:
        inputs.append((f"truncated at byte {off} of {size}" + (" (all data present)" if off >= data_complete else ""),
                       from_log("rect", lambda b, off=off: b[:off]), "cut-all" if off >= data_complete else "cut"))

    def flip_at(pos, mask=0x10):
        def m(b):
            b[pos] ^= mask
            return b
        return m
    regions = [
        ("leading magic", 3), ("header record (library string)", first(0x01)[1] + 20),
        ("first chunk: message_start_time", chunks[0][1] + 9 + 2),
        ("first chunk: uncompressed_size", chunks[0][1] + 9 + 16 + 1),
        ("first chunk: uncompressed_crc", chunks[0][1] + 9 + 24),
        ("first chunk: compression string", chunks[0][1] + 9 + 32),
        ("first chunk: payload", chunks[0][1] + 9 + chunks[0][2] // 2),
        ("last chunk: payload", chunks[-1][1] + 9 + chunks[-1][2] * 2 // 3),
        ("last chunk: record length", chunks[-1][1] + 3),
        ("first message index", first(0x07)[1] + 20),
        ("metadata record", first(0x0C)[1] + 30),
        ("data-end CRC", data_end[1] + 9),
        ("summary: schema", first(0x03)[1] + 40),
        ("summary: channel", first(0x04)[1] + 15),
        ("summary: statistics", first(0x0B)[1] + 12),
        ("summary: chunk index", first(0x08)[1] + 30),
        ("summary: metadata index", first(0x0D)[1] + 12),
        ("summary offset record", first(0x0E)[1] + 12),
        ("footer: summary_start", footer[1] + 9 + 1),
        ("footer: summary CRC", footer[1] + 9 + 16),
        ("trailing magic", size - 2),
    ]
    for name, pos in regions:
        inputs.append((f"bit flipped: {name} (byte {pos})", from_log("rect", flip_at(pos)), False))
    inputs.append(("bit flipped: S3QT log, chunk payload",
                   from_log("pose", lambda b: flip_at(mcap_records(bytes(b))[2][1] + 500)(b)), False))

    def zero_footer(b):
        for i in range(footer[1], size - 8):
            b[i] = 0
        return b
    inputs.append(("footer zeroed", from_log("rect", zero_footer), False))
    inputs.append(("garbage appended", from_log("rect", lambda b: b + b"\xde\xad\xbe\xef" * 64), False))
    other = open(T.logs["pose"], "rb").read()
    inputs.append(("two logs concatenated", from_log("rect", lambda b: b + other), False))
    inputs.append(("a log concatenated with itself", from_log("rect", lambda b: b + b), False))
    rng = random.Random(5)
    inputs.append(("random bytes", lambda d: wfile(d, "in.mcap", bytes(rng.randrange(256) for _ in range(4096))), False))
    inputs.append(("MCAP magic + random bytes", lambda d: wfile(d, "in.mcap", b"\x89MCAP0\r\n" + bytes(rng.randrange(256) for _ in range(4096))), False))
    inputs.append(("empty file", lambda d: wfile(d, "in.mcap", b""), False))
    inputs.append(("a TOML file", lambda d: wfile(d, "in.mcap", T.rect), False))
    inputs.append(("a directory", lambda d: os.makedirs(os.path.join(d, "in.mcap")), False))
    inputs.append(("/dev/zero", lambda d: os.symlink("/dev/zero", os.path.join(d, "in.mcap")), False))
    inputs.append(("a FIFO with no writer", lambda d: mkfifo(os.path.join(d, "in.mcap")), False))
    inputs.append(("missing file", lambda d: None, False))

    # whole: as the run; damaged (a flip, garbage, not a log): refused, 2; cut short (a killed
    # writer): summary reads up to the last complete chunk, says so, and exits 3 (or 2), plot may
    # draw it with the warning; cut after every message: exit 0 is fine with the warning
    for name, make, kind in inputs:
        if kind is True:
            es, ep, er, ec = ({"fail"} if "pass failed" in name else {"ok"}), {"ok"}, {"ok"}, {"ok", "fail"}
        elif kind == "cut":
            es, ep, er, ec = {"run", "bad"}, {"ok", "bad"}, {"ok", "bad"}, {"run", "bad"}
        elif kind == "cut-all":
            es, ep, er, ec = {"ok", "run", "bad"}, {"ok", "bad"}, {"ok", "bad"}, {"ok", "run", "bad"}
        else:
            es, ep, er, ec = {"bad"}, {"bad"}, {"ok", "bad"}, {"run", "bad"}
        warn = None if kind is True or kind is False else warned
        T.add("4-logs", f"summary: {name}", make, [[S, "summary", "in.mcap"]], [es], file="in.mcap",
              toml=False, rule=warn)
        T.add("4-logs", f"plot: {name}", make, [[S, "plot", "in.mcap", "-o", "p.png"]],
              [ep], file="in.mcap", toml=False, out_kind="png", rule=warn)
        T.add("4-logs", f"recover: {name}", make,
              [[S, "recover", "in.mcap", "-o", "rec.mcap"], [S, "summary", "rec.mcap"]],
              [er, ec], file="in.mcap", toml=False, out_kind="mcap", located_steps=[0],
              rule=recover_rule(kind is True or kind == "cut-all"))
    # output places of plot and recover
    good = lambda d: shutil.copy(T.logs["rect"], os.path.join(d, "in.mcap"))
    for cmd in ("plot", "recover"):
        ext = "png" if cmd == "plot" else "mcap"
        for name, out, exp, prep in [
            ("-o a folder", "odir", {"bad"}, lambda d: os.makedirs(os.path.join(d, "odir"))),
            ("-o newdir/", "newdir/", {"bad"}, None),
            ("-o under a file", f"afile/x.{ext}", {"bad"}, lambda d: wfile(d, "afile", "x")),
            ("-o /dev/null", "/dev/null", {"ok"} if cmd == "recover" else {"ok", "bad"}, None),
            ("-o /dev/full", "/dev/full", {"run", "bad"}, None),
            ("-o a FIFO without reader", f"f.{ext}", {"bad"}, lambda d, ext=ext: mkfifo(os.path.join(d, f"f.{ext}"))),
            ("-o the input itself", "in.mcap", {"ok", "bad"}, None),
            ("-o name with ESC/newline", f"x\x1b[31m\ny.{ext}", {"ok"}, None),
        ]:
            def setup(d, prep=prep):
                good(d)
                if prep:
                    prep(d)
            T.add("4-logs", f"{cmd} {name}", setup, [[S, cmd, "in.mcap", "-o", out]], [exp],
                  file=None, toml=False, out_kind=("png" if cmd == "plot" else "mcap"),
                  rule=input_intact if "input itself" in name else None)


def warned(steps, d, subs):
    r = steps[0]
    if r["rc"] == 0 and not re.search(r"warning|cut short|no summary|damaged|incomplete", r["err"] + r["out"]):
        return "exit 0 on a cut log without saying it is cut"
    return None


def check_equals_fly(steps, d, subs):
    if len(steps) > 1 and steps[0]["rc"] == 0 and steps[1]["rc"] == 2:
        return "fly --check accepted (0) what fly then refused as bad input (2): " + first_lines(steps[1]["err"], 1)[:200]
    return None


def input_intact(steps, d, subs):
    p = os.path.join(d, "in.mcap")
    try:
        same = open(p, "rb").read() == open(os.path.join(subs["fx"], "rect.mcap"), "rb").read()
    except OSError:
        same = False
    if not same and steps[0]["rc"] != 0:
        return "the input log was damaged by a failed command writing onto itself"
    if steps[0]["rc"] == 0 and not whole("mcap" if steps[0]["argv"][1] == "recover" else "png", p):
        return "exit 0, but the file written onto the input is not whole"
    return None


def recover_rule(is_whole):
    def rule(steps, d, subs):
        r0, r1 = steps[0], steps[1]
        if r0["rc"] == 0 and not is_whole and r1["rc"] == 0:
            return "recover exit 0 and its copy's summary exit 0: a damaged log reported as whole"
        if r0["rc"] == 0 and not whole("mcap", os.path.join(d, "rec.mcap")):
            return "recover exit 0 but rec.mcap is not a whole MCAP file"
        if r0["rc"] not in (0, None) and os.path.exists(os.path.join(d, "rec.mcap")):
            return f"recover exit {r0['rc']} left rec.mcap under its final name"
        return None
    return rule


# ----------------------------------------------------------------------------------------
# surface 5: scenario files, check = run

def ring(n, radius=0.45, height=-0.05, tilt=30.0, phi=65.0):
    items = []
    for i in range(n):
        a = 2 * math.pi * i / max(n, 1)
        r = [radius * math.cos(a), radius * math.sin(a), height]
        t = math.radians(tilt)
        p = [math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)]
        items.append("{ r = [%r, %r, %r], p = [%r, %r, %r], phi_deg = %r }" % (*r, *p, phi))
    return "[" + ", ".join(items) + "]"


def gen_scenarios(T):
    S = "SMQT"
    R, P = T.rect, T.pose

    def scase(name, text, exp, key=None, plausible=False, fname="s.toml"):
        """exp: 'bad' (refused at check and run), 'ok' (check 0, run 0/1) or 'any' (either,
        but check and run must agree)."""
        def setup(d):
            wfile(d, fname, text)
        if exp == "bad":
            e = [{"bad"}, {"bad"}]
        elif exp == "ok":
            e = [{"ok"}, {"ok", "fail"}]
        else:
            e = [{"ok", "bad"}, {"ok", "fail", "bad", "run"}]
        T.add("5-scenario", name, setup,
              [[S, "check", fname], [S, "run", fname, "--no-log", "--json"]], e, file=fname, key=key,
              rule=check_equals_run(plausible))

    sk = lambda base, sec, k, v: set_key(base, sec, k, v)
    # top level
    for v, exp in [("0.0", "bad"), ("-1.0", "bad"), ("1e300", "bad"), ("1e-300", "bad"), ("nan", "bad"),
                   ("inf", "bad"), ('"1"', "bad"), ("0.004", "bad"), ("0.005", "ok"), ("1", "ok")]:
        scase(f"duration = {v}", re.sub(r"(?m)^duration = .*$", f"duration = {v}", R, count=1), exp, key="duration")
    for k, v, exp in [("max_duration", "0.1", "bad"), ("max_duration", "nan", "bad"), ("max_duration", "-1.0", "bad"),
                      ("seed", "-1", "bad"), ("seed", "18446744073709551616", "bad"), ("seed", "1.5", "bad"),
                      ("seed", "18446744073709551615", "ok"), ("engine", '"reduced"', "ok"), ("engine", '"warp"', "bad"),
                      ("name", "5", "bad"), ("bogus_top", "1", "bad"), ("name", '"\\u001b[2Jx\\u202e"', "ok")]:
        scase(f"{k} = {v}", sk(R, None, k, v), exp, key=k)
    # model
    for v, exp in [("0.0", "bad"), ("-9.81", "bad"), ("1e-300", "any"), ("1e-3", "any"), ("1e3", "bad"),
                   ("1e300", "bad"), ("nan", "bad"), ("inf", "bad"), ("1.62", "ok")]:
        scase(f"model.gravity = {v}", sk(R, "model", "gravity", v), exp, key="model.gravity")
    for k, v, exp in [("preset", '"nope"', "bad"), ("tip", "[0.0, 0.0]", "bad"), ("tip", "[nan, 0.0, 0.0]", "bad"),
                      ("tip", "[1e300, 0.0, 0.0]", "bad"), ("tip", "[100.0, 0.0, 0.0]", "any"),
                      ("tip", '"front"', "bad"),
                      ("tool", "{ mass = 0.0 }", "bad"), ("tool", "{ mass = -1.0 }", "bad"),
                      ("tool", "{ mass = 1e-300 }", "any"), ("tool", "{ mass = 1e300 }", "bad"),
                      ("tool", "{ mass = nan }", "bad"), ("tool", "{ inertia = [0.0, 0.0, 0.0] }", "bad"),
                      ("tool", "{ inertia = [1.0, 1.0, 3.0] }", "bad"), ("tool", "{ inertia = [-1.0, 1.0, 1.0] }", "bad"),
                      ("tool", "{ inertia = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }", "bad"),
                      ("tool", "{ inertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }", "bad"),
                      ("tool", "{ inertia = [1e-300, 1e-300, 1e-300] }", "any"),
                      ("tool", "{ inertia = [1e300, 1e300, 1e300] }", "bad"),
                      ("tool", "{ inertia = [1.0, 2.0] }", "bad"), ("tool", "{ mas = 1.0 }", "bad")]:
        scase(f"model.{k} = {v}", sk(R, "model", k, v), exp, key=f"model.{k}")
    for k, v, exp in [("mass", "0.0", "bad"), ("mass", "-1.0", "bad"), ("mass", "1e300", "bad"),
                      ("mass", "nan", "bad"), ("mass", "1e-300", "any"), ("arm_length", "0.0", "bad"),
                      ("arm_length", "1e300", "any"), ("rotor_thrust_max", "1e300", "any"),
                      ("rotor_thrust_max", "1e-300", "bad"), ("rotor_thrust_coefficient", "1e-300", "any"),
                      ("rotor_drag_coefficient", "1e300", "any"), ("motor_time_constant", "1e-300", "any"),
                      ("motor_time_constant", "1e300", "any"), ("inertia", "[1e-300, 1e-300, 1e-300]", "any"),
                      ("inertia", "[3.6e-3, 3.6e-3]", "bad"), ("colour", '"red"', "bad")]:
        scase(f"model.quadrotor.{k} = {v}", R.replace('preset = "s2qt-ideal"', f'preset = "s2qt-ideal"\nquadrotor = {{ {k} = {v} }}'),
              exp, key=f"model.quadrotor.{k}")
    scase("model.quadrotors: 1 entry for 2", R.replace('preset = "s2qt-ideal"', 'preset = "s2qt-ideal"\nquadrotors = [{ mass = 0.6 }]'),
          "bad", key="model.quadrotors")
    scase("model.quadrotors: 3 entries for 2", R.replace('preset = "s2qt-ideal"', 'preset = "s2qt-ideal"\nquadrotors = [{}, {}, {}]'),
          "bad", key="model.quadrotors")
    # attachments: N = 0 .. 12, geometry
    for n in range(0, 13):
        exp = "bad" if n < 2 or n > 8 else "any"
        ctl = '\n[controller]\nkind = "s2qt"\n' if n == 2 else ""
        text = P.replace('preset = "s3qt"', f'preset = "s3qt"\nattachments = {ring(n)}')
        scase(f"N = {n} attachments (ring)", text, exp, key="model.attachments")
    scase("3 collinear attachments", P.replace('preset = "s3qt"', 'preset = "s3qt"\nattachments = [{ r = [-0.4, 0.0, 0.0], p = [0, 0, 1], phi_deg = 60.0 }, { r = [0.0, 0.0, 0.0], p = [0, 0, 1], phi_deg = 60.0 }, { r = [0.4, 0.0, 0.0], p = [0, 0, 1], phi_deg = 60.0 }]'),
          "bad", key="model")
    scase("3 attachments at one point", P.replace('preset = "s3qt"', 'preset = "s3qt"\nattachments = [{ r = [0.4, 0.0, 0.0], p = [0, 0, 1], phi_deg = 60.0 }, { r = [0.4, 0.0, 0.0], p = [0, 0, 1], phi_deg = 60.0 }, { r = [0.0, 0.4, 0.0], p = [0, 0, 1], phi_deg = 60.0 }]'),
          "bad", key="model.attachments")
    scase("cone axis [0, 0, 0]", P.replace('preset = "s3qt"', 'preset = "s3qt"\nattachments = ' + re.sub(r"p = \[[^\]]*\]", "p = [0.0, 0.0, 0.0]", ring(3), count=1)),
          "bad", key="model.attachments")
    scase("cone axes pointing up", P.replace('preset = "s3qt"', 'preset = "s3qt"\nattachments = ' + ring(3, tilt=180.0)),
          "bad", key="model")
    for phi, exp in [(0.0, "bad"), (90.0, "any"), (180.0, "bad"), (-10.0, "bad"), (1e-300, "bad"),
                     (89.99999, "any"), (float("nan"), "bad"), (5.0, "bad")]:
        att = ring(3, phi=phi).replace("nan", "nan")
        scase(f"phi_deg = {phi}", P.replace('preset = "s3qt"', f'preset = "s3qt"\nattachments = {att}'),
              exp, key="phi_deg")
    scase("attachment r = 1e300", P.replace('preset = "s3qt"', 'preset = "s3qt"\nattachments = ' + ring(3, radius=1e300)),
          "bad", key="model.attachments")
    scase("attachment r = 1e-7 apart", P.replace('preset = "s3qt"', 'preset = "s3qt"\nattachments = ' + ring(3, radius=1e-7)),
          "bad", key="model.attachments")
    # controller
    scase("controller.kind s3qt with 2 quadrotors", sk(R, "controller", "kind", '"s3qt"'), "bad", key="controller.kind")
    scase("controller.kind s2qt with 3 quadrotors", sk(P, "controller", "kind", '"s2qt"'), "any", key="controller.kind")
    for k, v, exp in [("k_e", "0.0", "bad"), ("k_e", "-1.0", "bad"), ("k_r", "1e300", "bad"),
                      ("k_x", "nan", "bad"), ("k_omega", "1e-300", "any"), ("k_y", "inf", "bad"), ("k_z", "1.0", "bad")]:
        scase(f"controller.gains.{k} = {v}", sk(R, "controller.gains", k, v), exp, key=f"controller.gains.{k}")
    for k, v, exp in [("roll_damping", "-1.0", "bad"), ("roll_damping", "1e300", "any"), ("roll_damping", "nan", "bad")]:
        scase(f"controller.{k} = {v}", sk(R, "controller", k, v), exp, key=f"controller.{k}")
    rob = lambda k, v: R + f"\n[controller.robust]\npredict = true\nobserver_gain = 10.0\n{k} = {v}\n"
    for k, v, exp in [("observer_gain", "1e300", "bad"), ("observer_gain", "200.0", "bad"),
                      ("max_step", "0.0", "bad"), ("max_step", "1e-300", "any"), ("actuation_delay", "1e300", "bad"),
                      ("actuation_delay", "0.3", "bad"), ("max_force", "nan", "bad"), ("max_torque", "-1.0", "bad")]:
        text = rob(k, v).replace(f"observer_gain = 10.0\n{k}", k) if k == "observer_gain" else rob(k, v)
        scase(f"controller.robust.{k} = {v}", text, exp, key=f"controller.robust.{k}")
    # allocator
    for k, v, exp in [("kind", '"closed-form"', "ok"), ("kind", '"simplex"', "bad"), ("rho", "0.0", "bad"),
                      ("rho", "1e300", "any"), ("rho", "nan", "bad"), ("residual_weights", "[1, 1, 10, 1, 1]", "bad"),
                      ("residual_weights", "[0, 1, 10, 1, 1, 1]", "bad"), ("tolerance", "-1.0", "bad"),
                      ("tolerance", "nan", "bad"), ("tolerance", "1e300", "any"), ("max_iterations", "0", "bad"),
                      ("max_iterations", "18446744073709551615", "any"), ("weights", "[1.0]", "bad"),
                      ("weights", "[0.0, 1.0]", "bad"), ("weights", "[1e300, 1.0]", "any"), ("thrust_limits", "false", "ok")]:
        scase(f"allocator.{k} = {v}", sk(R, "allocator", k, v), exp, key=f"allocator.{k}")
    scase("allocator closed-form with 3 quadrotors", sk(P, "allocator", "kind", '"closed-form"'), "bad", key="allocator.kind")
    # attitude
    for k, v, exp in [("k_r", "0.0", "bad"), ("k_r", "1e300", "any"), ("k_r", "nan", "bad"), ("k_omega", "-1.0", "bad"),
                      ("yaw_deg", "1e300", "any"), ("yaw_deg", "nan", "bad"), ("yaw_deg", "720.0", "ok"),
                      ("k_r", "1e7", "any")]:
        scase(f"attitude.{k} = {v}", sk(R, "attitude", k, v), exp, key=f"attitude.{k}", plausible=(v == "1e7"))
    # reference
    for k, v, exp in [("kind", '"spiral"', "bad"), ("centre", "[0.0, 0.0]", "bad"), ("width", "0.0", "bad"),
                      ("width", "-1.0", "bad"), ("width", "1e300", "bad"), ("period", "0.0", "bad"),
                      ("period", "1e-300", "any"), ("period", "nan", "bad"), ("t0", "nan", "bad"),
                      ("t0", "-1e300", "any"), ("attitude_deg", "[1e300, 0.0, 0.0]", "bad"),
                      ("attitude_deg", "[nan, 0.0, 0.0]", "bad"), ("attitude_deg", "[0.0, 95.0, 0.0]", "any"),
                      ("plane", '"up-down"', "bad"), ("centre", "[0.0, 0.0, 1e300]", "bad"),
                      ("centre", "[0.0, 0.0, 20000.0]", "bad"), ("height", "50.0", "any")]:
        scase(f"reference.{k} = {v}", sk(R, "reference", k, v), exp, key=f"reference.{k}", plausible=(k == "height"))
    scase("reference.period = 1e-300 with t0 = 0 (moving at once)",
          sk(sk(R, "reference", "period", "1e-300"), "reference", "t0", "0.0"), "any", key="reference.period")
    scase("reference.t0 = -1e300, period 20", sk(R, "reference", "t0", "-1e300"), "any", key="reference.t0")
    scase("reference circle radius 1e300", re.sub(r"(?s)\[reference\].*?(?=\n# The initial)",
          '[reference]\nkind = "circle"\ncentre = [0.0, 0.0, -1.5]\nradius = 1e300\nperiod = 10.0\n', R), "bad", key="reference.radius")
    scase("reference hold without tip", re.sub(r"(?s)\[reference\].*?(?=\n# The initial)", '[reference]\nkind = "hold"\n', R),
          "bad", key="reference.tip")
    scase("reference min-jerk duration 0", re.sub(r"(?s)\[reference\].*?(?=\n# The initial)",
          '[reference]\nkind = "min-jerk"\nstart = [0.0, 0.0, -1.5]\nend = [0.1, 0.0, -1.5]\nt0 = 0.0\nduration = 0.0\n', R),
          "bad", key="reference.duration")
    wp = lambda moves: re.sub(r"(?s)\[reference\].*?(?=\n# The initial)", '[reference]\nkind = "waypoints"\nstart = [0.0, 0.0, -1.5]\n' + moves, P)
    scase("waypoints overlapping moves", wp("moves = [{ t0 = 0.0, duration = 2.0, tip = [0.1, 0.0, -1.5] }, { t0 = 1.0, duration = 2.0, tip = [0.0, 0.0, -1.5] }]\n"),
          "bad", key="reference.moves")
    scase("waypoints out of order", wp("moves = [{ t0 = 5.0, duration = 1.0, tip = [0.1, 0.0, -1.5] }, { t0 = 1.0, duration = 1.0, tip = [0.0, 0.0, -1.5] }]\n"),
          "bad", key="reference.moves")
    scase("waypoints no moves", wp("moves = []\n"), "any", key="reference.moves")
    scase("waypoints move to 1e300", wp("moves = [{ t0 = 0.0, duration = 1.0, tip = [1e300, 0.0, -1.5] }]\n"),
          "bad", key="reference.moves")
    # initial
    for k, v, exp in [("tip_offset", "[1e300, 0.0, 0.0]", "bad"), ("tip_offset", "[nan, 0.0, 0.0]", "bad"),
                      ("tip_offset", "[100.0, 0.0, 0.0]", "bad"), ("tip_offset", "[1.0, 0.0, 0.0]", "any"),
                      ("attitude_offset_deg", "[179.0, 0.0, 0.0]", "bad"),
                      ("attitude_offset_deg", "[1e300, 0.0, 0.0]", "bad"), ("attitude_offset_deg", "[0.0, 0.0]", "bad")]:
        scase(f"initial.{k} = {v}", sk(R, "initial", k, v), exp, key=f"initial.{k}",
              plausible=(v == "[1.0, 0.0, 0.0]"))
    # disturbances
    tf = lambda s: R + "\n[[disturbances.tip_force]]\n" + s + "\n"
    for s, exp, pl in [("start = 0.05\nhold = 0.1\nforce = [1e300, 0.0, 0.0]", "bad", False),
                       ("start = 0.05\nhold = 0.1\nforce = [1e6, 0.0, 0.0]", "any", True),
                       ("start = 0.05\nhold = 0.1\nforce = [nan, 0.0, 0.0]", "bad", False),
                       ("start = 0.05\nramp = -1.0\nhold = 0.1\nforce = [1.0, 0.0, 0.0]", "bad", False),
                       ("start = 0.05\nhold = 0.0\nforce = [1.0, 0.0, 0.0]", "bad", False),
                       ("start = nan\nhold = 0.1\nforce = [1.0, 0.0, 0.0]", "bad", False),
                       ("start = 0.05\nhold = 1e300\nforce = [2.0, 0.0, 0.0]", "any", False),
                       ("start = 0.05\nhold = 0.1\nforce = [2.0, 0.0]", "bad", False)]:
        scase(f"tip_force {s.splitlines()[-1]} ({s.splitlines()[1]})", tf(s), exp, key="disturbances.tip_force", plausible=pl)
    gu = lambda s: R.replace("[disturbances.wind]\nsteady = [0.0, 0.0, 0.0]",
                             "[disturbances.wind]\nsteady = [0.0, 0.0, 0.0]\ngusts = [{ " + s + " }]")
    for s, exp, pl in [("start = 0.0, duration = 0.1, peak = [1e300, 0.0, 0.0]", "bad", False),
                       ("start = 0.0, duration = 0.1, peak = [999.0, 0.0, 0.0]", "any", True),
                       ("start = 0.0, duration = 0.0, peak = [1.0, 0.0, 0.0]", "bad", False),
                       ("start = 0.0, duration = 1e-300, peak = [1.0, 0.0, 0.0]", "any", False),
                       ("start = 0.0, duration = 0.1, peak = [nan, 0.0, 0.0]", "bad", False)]:
        scase(f"gust {s}", gu(s), exp, key="disturbances.wind.gusts", plausible=pl)
    for k, v, exp, pl in [("steady", "[1e300, 0.0, 0.0]", "bad", False), ("steady", "[999.0, 0.0, 0.0]", "any", True),
                          ("steady", "[nan, 0.0, 0.0]", "bad", False), ("steady", "[1.0, 0.0]", "bad", False)]:
        scase(f"wind.{k} = {v}", sk(R, "disturbances.wind", k, v), exp, key=f"disturbances.wind.{k}", plausible=pl)
    for k, v, exp in [("quad_linear", "-1.0", "bad"), ("quad_linear", "1e300", "bad"), ("quad_quadratic", "nan", "bad"),
                      ("tool_quadratic", "1.7e308", "bad"), ("tool_linear", "50.0", "any")]:
        scase(f"drag.{k} = {v}", sk(R, "disturbances.drag", k, v), exp, key=f"disturbances.drag.{k}", plausible=True)
    ct = lambda s: R + "\n[disturbances.contact]\n" + s + "\n"
    scase("contact normal [0,0,0]", ct("point = [0.0, 0.0, -1.0]\nnormal = [0.0, 0.0, 0.0]"), "bad", key="normal")
    scase("contact point nan", ct("point = [nan, 0.0, -1.0]\nnormal = [0.0, 0.0, 1.0]"), "bad", key="point")
    scase("contact friction -1", ct("point = [0.0, 0.0, -1.0]\nnormal = [0.0, 0.0, 1.0]\nfriction = -1.0"), "bad", key="friction")
    scase("contact with reduced engine", sk(ct("point = [0.0, 0.0, -1.0]\nnormal = [0.0, 0.0, 1.0]"), None, "engine", '"reduced"'),
          "bad", key="contact")
    scase("contact plane through the tool", ct("point = [0.0, 0.0, -1.5]\nnormal = [0.0, 0.0, 1.0]"), "any", key="contact", plausible=True)
    # sensors
    for k, v, exp, pl in [("position_std", "1e300", "bad", False), ("position_std", "10000.0", "any", True),
                          ("position_std", "1.0", "any", True), ("velocity_std", "nan", "bad", False),
                          ("attitude_std_deg", "181.0", "bad", False), ("omega_std", "inf", "bad", False),
                          ("force_std", "1e300", "any", True), ("force_std", "-1.0", "bad", False),
                          ("rate", "0.0", "bad", False), ("rate", "1e300", "bad", False), ("rate", "300.0", "bad", False),
                          ("latency", "1e300", "bad", False), ("latency", "-1.0", "bad", False),
                          ("latency", "0.19", "any", True), ("latency", "0.3", "bad", False), ("latency", "nan", "bad", False),
                          ("noise", '"on"', "bad", False)]:
        scase(f"sensors.{k} = {v}", sk(R, "sensors", k, v), exp, key=f"sensors.{k}", plausible=pl)
    # rates
    for k, v, exp in [("physics", "0.0", "bad"), ("physics", "1e300", "bad"), ("physics", "1e-300", "bad"),
                      ("physics", "999.0", "bad"), ("physics", "nan", "bad"), ("attitude", "333.0", "bad"),
                      ("control", "0.5", "bad"), ("control", "1000.0", "any"), ("log_decimation", "0", "bad"),
                      ("log_decimation", "18446744073709551615", "any"), ("physics", "1e6", "any")]:
        scase(f"rates.{k} = {v}", sk(R, "rates", k, v), exp, key=f"rates.{k}")
    # plant
    for k, v, exp, pl in [("cone_limit_hz", "0.0", "bad", False), ("cone_limit_hz", "1e300", "any", False),
                          ("max_position", "0.0", "bad", False), ("max_position", "1e-300", "bad", False),
                          ("max_speed", "1e-300", "any", True), ("max_tip_error", "1e-300", "any", True),
                          ("max_tilt_deg", "0.0", "bad", False), ("max_tilt_deg", "1e300", "any", False),
                          ("max_tilt_deg", "180.0", "any", False), ("max_angular_rate", "nan", "bad", False),
                          ("cone_limit_damping", "-1.0", "bad", False)]:
        scase(f"plant.{k} = {v}", sk(R, "plant", k, v), exp, key=f"plant.{k}", plausible=pl)
    # mismatch
    for k, v, exp, pl in [("tool_mass_scale", "0.0", "bad", False), ("tool_mass_scale", "1e300", "any", False),
                          ("tool_mass_scale", "100.0", "any", True), ("phi_deg_delta", "100.0", "bad", False),
                          ("tool_com_offset", "[1e300, 0.0, 0.0]", "bad", False), ("motor_time_constant_scale", "1e300", "any", False),
                          ("bogus", "1.0", "bad", False)]:
        scase(f"mismatch.{k} = {v}", R + f"\n[mismatch]\n{k} = {v}\n", exp, key=f"mismatch.{k}", plausible=pl)
    # pass
    for k, v, exp in [("after", "-1.0", "bad"), ("max_tip_rms", "0.0", "bad"), ("max_tip_rms", "nan", "bad"),
                      ("max_infeasible_ticks", "-1", "bad"), ("max_tip_rmss", "0.1", "bad"), ("after", "1e300", "any")]:
        scase(f"pass.{k} = {v}", sk(R, "pass", k, v), exp, key=f"pass.{k}")
    # TOML level
    scase("empty scenario file", "", "bad", key="duration")
    scase("duplicate key", R.replace("seed = 1", "seed = 1\nseed = 2"), "bad", key="seed")
    scase("binary scenario", "\x00\x01\xfe" * 50, "bad", key="scenario")
    scase("model = a string", re.sub(r"(?s)\[model\]\npreset = \"s2qt-ideal\"\n", "", R).replace("engine = \"rapier\"", 'engine = "rapier"\nmodel = "s2qt"'),
          "bad", key="model")
    scase("syntax error", R + "\n[rates\n", "bad", key="rates")
    scase("raw ESC in a scenario string", R.replace('name = "s2qt-rectangle"', 'name = "a\x1b[2Jb"'), "bad", key="name")
    scase("20 MB scenario (input bound)", R + "#" * 20_000_000 + "\n", "bad")


def check_equals_run(plausible):
    def rule(steps, d, subs):
        c, r = steps[0], steps[1]
        if c["rc"] is None or r["rc"] is None:
            return None
        if c["rc"] == 0 and r["rc"] == 2:
            return "check accepted (0) what run then refused (2)"
        if c["rc"] == 0 and r["rc"] == 3:
            diverged = "diverged" in (r["out"] + r["err"]) or "infeasible" in (r["out"] + r["err"])
            if plausible and diverged:
                return None
            return ("check accepted (0) what run then failed on (3)"
                    + ("" if diverged else ", not a divergence") + ": " + first_lines(r["err"] or r["out"], 1)[:200])
        if c["rc"] == 2 and r["rc"] in (0, 1, 3):
            return f"check refused (2) what run then ran (exit {r['rc']})"
        return None
    return rule


# ----------------------------------------------------------------------------------------
# surface 6: command-line arguments

def gen_args(T):
    S = "SMQT"
    BAD, OK = {"bad"}, {"ok"}
    scen = lambda d: wfile(d, "s.toml", T.rect)

    def acase(name, argv, exp, prep=scen, file=None, raw=(), rule=None, kind=None):
        def setup(d):
            if prep:
                return prep(d)
        T.add("6-args", name, setup, [argv], [exp], file=file, toml=False, raw_forbidden=list(raw),
              rule=rule, out_kind=kind)

    for v, exp in [("0", BAD), ("-1", BAD), ("1e300", BAD), ("nan", BAD), ("NaN", BAD), ("inf", BAD),
                   ("-inf", BAD), ("99999999999999999999999", BAD), ("1e-300", BAD), ("0x10", BAD),
                   ("", BAD), ("1s", BAD), ("0.2", OK), ("-0", BAD), ("1e-3", BAD), ("3601", BAD),
                   ("5e-324", BAD), (" 0.2", {"ok", "bad"}), ("0.2\n", {"ok", "bad"})]:
        acase(f"run --duration {v!r}", [S, "run", "s.toml", "--no-log", "--duration", v], exp)
    for v, exp in [("18446744073709551615", OK), ("18446744073709551616", BAD), ("-1", BAD), ("1.5", BAD),
                   ("", BAD), ("99999999999999999999999999", BAD), ("0x1", BAD), ("+5", {"ok", "bad"})]:
        acase(f"run --seed {v!r}", [S, "run", "s.toml", "--no-log", "--seed", v], exp)
    acase("unknown flag --frobnicate", [S, "run", "s.toml", "--frobnicate"], BAD)
    acase("unknown subcommand", [S, "frobnicate"], BAD)
    acase("no subcommand", [S], BAD)
    acase("run with neither file nor --builtin", [S, "run", "--no-log"], BAD)
    acase("run with file and --builtin", [S, "run", "s.toml", "--builtin", "s2qt-rectangle", "--no-log"], BAD)
    acase("run --builtin nope", [S, "run", "--builtin", "nope", "--no-log"], BAD)
    acase("run --builtin with ESC", [S, "run", "--builtin", "x\x1b[2J", "--no-log"], BAD)
    acase("run --no-log and -o together", [S, "run", "s.toml", "--no-log", "-o", "x.mcap"], {"ok", "bad"})
    acase("run --json --quiet", [S, "run", "s.toml", "--no-log", "--json", "-q"], OK)
    acase("run default output (NAME.mcap in cwd)", [S, "run", "s.toml"], OK, kind="mcap")
    # -o odd places
    for name, out, exp, prep in [
        ("-o a folder", "odir", BAD, lambda d: (scen(d), os.makedirs(os.path.join(d, "odir")))),
        ("-o newdir/", "newdir/", BAD, None), ("-o missing/x.mcap", "missing/x.mcap", {"ok", "bad"}, None),
        ("-o under a file", "afile/x.mcap", BAD, lambda d: (scen(d), wfile(d, "afile", "x"))),
        ("-o /dev/null", "/dev/null", OK, None), ("-o /dev/full", "/dev/full", {"run", "bad"}, None),
        ("-o FIFO without reader", "f.mcap", BAD, lambda d: (scen(d), mkfifo(os.path.join(d, "f.mcap")))),
        ("-o the scenario itself", "s.toml", {"ok", "bad"}, None), ("-o empty", "", BAD, None),
        ("-o /proc/version", "/proc/version", {"bad", "run"}, None),
        ("-o 300-byte name", "o" * 300 + ".mcap", BAD, None),
        ("-o 5000-byte path", "/".join(["p" * 200] * 25) + "/x.mcap", BAD, None),
        ("-o name with ESC", "x\x1b[31m.mcap", OK, None), ("-o name with newline", "x\ny.mcap", OK, None),
        ("-o name with U+202E", "x\u202egpj.mcap", OK, None), ("-o non-UTF-8 name", b"x\xff.mcap", OK, None),
    ]:
        acase(f"run {name}", [S, "run", "s.toml", "-o", out], exp, prep=prep or scen,
              raw=[r for r in ("x\x1b[31m", "x\ny", "x\u202egpj") if r in str(out)], kind="mcap")
    # odd scenario file names
    for fn in ["a\x1b[31mb.toml", "a\nb.toml", "\u202elmot.s", "-s.toml", " s.toml", "s.toml ", "--s.toml"]:
        acase(f"scenario named {fn!r}", [S, "check", "--", fn], OK,
              prep=lambda d, fn=fn: wfile(d, fn, T.rect),
              raw=[x for x in ("a\x1b[31mb", "a\nb", "\u202elmot") if x in fn])
        acase(f"missing scenario named {fn!r}", [S, "check", "--", "missing" + fn], BAD, prep=None,
              file="missing", raw=[x for x in ("a\x1b[31mb", "a\nb", "\u202elmot") if x in fn])
    acase("bad scenario named with ESC", [S, "check", "b\x1b[31m.toml"], BAD,
          prep=lambda d: wfile(d, "b\x1b[31m.toml", "duration = -1\n"), raw=["b\x1b[31m"])
    acase("scenario path 5000 bytes", [S, "check", "/".join(["z" * 200] * 25) + ".toml"], BAD, prep=None)
    acase("scenario path component 300 bytes", [S, "check", "z" * 300 + ".toml"], BAD, prep=None)
    acase("scenario path non-UTF-8", [S, "check", b"\xff\xfe.toml"], BAD, prep=None)
    acase("check /dev/zero", [S, "check", "/dev/zero"], BAD, prep=None, file="/dev/zero")
    acase("check a directory", [S, "check", "."], BAD, prep=None)
    acase("check a FIFO without writer", [S, "check", "f.toml"], BAD, prep=lambda d: mkfifo(os.path.join(d, "f.toml")), file="f.toml")
    acase("check /dev/stdin (empty)", [S, "check", "/dev/stdin"], BAD, prep=None)
    # other commands' options
    for v, exp in [("90", BAD), ("nan", BAD), ("-0", {"ok", "bad"}), ("-5", BAD), ("1e300", BAD), ("89.999", OK)]:
        acase(f"design --max-tilt-deg {v}", [S, "design", "--preset", "s2qt-prototype", "--max-tilt-deg", v, "--tilt-steps", "3"], exp)
    for v, exp in [("1", BAD), ("202", BAD), ("0", BAD), ("-3", BAD), ("18446744073709551616", BAD), ("2", OK)]:
        acase(f"design --tilt-steps {v}", [S, "design", "--preset", "s2qt-prototype", "--tilt-steps", v], exp)
    acase("design --preset nope", [S, "design", "--preset", "nope"], BAD)
    acase("design with file and --preset", [S, "design", "s.toml", "--preset", "s3qt"], BAD)
    acase("design --json of a scenario", [S, "design", "s.toml", "--json", "--tilt-steps", "3"], OK)
    acase("summary --json of a whole log", [S, "summary", "in.mcap", "--json"], OK,
          prep=lambda d: shutil.copy(T.logs["rect"], os.path.join(d, "in.mcap")))
    acase("summary -q of a whole log", [S, "summary", "in.mcap", "-q"], OK,
          prep=lambda d: shutil.copy(T.logs["rect"], os.path.join(d, "in.mcap")),
          rule=lambda st, d, s: "summary -q printed output" if st[0]["out"].strip() else None)
    acase("scenarios --toml nope", [S, "scenarios", "--toml", "nope"], BAD)
    acase("scenarios --toml s3qt-pose", [S, "scenarios", "--toml", "s3qt-pose"], OK)
    acase("plot without -o", [S, "plot", "in.mcap"], BAD, prep=lambda d: shutil.copy(T.logs["rect"], os.path.join(d, "in.mcap")))
    acase("sweep-plot without --x", [S, "sweep-plot", "t.parquet", "-o", "p.png", "--metric", "tip_rms"], BAD,
          prep=lambda d: shutil.copy(T.table, os.path.join(d, "t.parquet")))
    acase("fly --check with ESC file name", [S, "fly", "--check", "f\x1b[31m.toml"], BAD, prep=None, raw=["f\x1b[31m"])
    acase("argument 100 kB long", [S, "check", "x" * 100000], BAD, prep=None)


# ----------------------------------------------------------------------------------------
# surface 7: design files

def gen_design(T):
    S = "SMQT"
    BAD, OK = {"bad"}, {"ok"}
    D = T.design

    def dcase(name, text, exp, key=None, out=None, prep=None, fname="d.toml", json_out=False, rule=None):
        def setup(d):
            if prep:
                prep(d)
            if text is not None:
                wfile(d, fname, text)
        if json_out and out is None:
            out = "best.toml"
        argv = [S, "design", "--optimize", fname]
        if out is not None:
            argv += ["-o", out]
        if json_out:
            argv += ["--json"]
        steps = [argv]
        exps = [exp]
        if out == "best.toml":
            steps.append([S, "check", "best.toml"])
            exps.append({"ok", "bad"})
        T.add("7-design", name, setup, steps, exps, file=None if name.startswith("design -o") else fname,
              key=key, out_kind="toml",
              located_steps=[0], rule=design_rule(rule), timeout=40,
              toml=fname not in ("/dev/zero", ".") and text is not None)

    def top(k, v):
        return re.sub(rf"(?m)^{k} = .*$", f"{k} = {v}", D, count=1) if re.search(rf"(?m)^{k} = ", D) \
            else D.replace('symmetry = "rotational"', f'symmetry = "rotational"\n{k} = {v}')

    sec = lambda s, k, v: set_key(D, s, k, v)
    dcase("the shipped design file, budget 20, -o best.toml", D, OK, out="best.toml")
    dcase("the shipped design file, --json", D, OK, json_out=True)
    for v, exp in [("0", BAD), ("1", BAD), ("9", BAD), ("12", BAD), ("-1", BAD), ("3.5", BAD), ("2", {"ok", "bad"}),
                   ("8", {"ok", "bad"}), ('"3"', BAD)]:
        dcase(f"quadrotors = {v}", top("quadrotors", v), exp, key="quadrotors", json_out=True)
    for v, exp in [('"mirror"', BAD), ('"spiral"', BAD), ('"none"', OK), ("1", BAD)]:
        dcase(f"symmetry = {v} (N = 3)", D.replace('symmetry = "rotational"', f"symmetry = {v}"), exp, key="symmetry", json_out=True)
    dcase("mirror with N = 4", D.replace('symmetry = "rotational"', 'symmetry = "mirror"\nquadrotors = 4'), OK, json_out=True)
    for k, v, exp in [("r_min", "[0.6, 0.6, 0.0]", {"ok", "bad"}), ("r_min", "[1.0, 1.0, 1.0]", BAD),
                      ("r_min", "[nan, 0.0, 0.0]", BAD), ("r_min", "[-1e308, -1e308, -1e308]", BAD),
                      ("r_max", "[inf, 0.6, 0.0]", BAD), ("r_min", "[-0.6, -0.6]", BAD),
                      ("tilt_deg", "[0.0, 181.0]", BAD), ("tilt_deg", "[50.0, 10.0]", BAD), ("tilt_deg", "[-1.0, 10.0]", BAD),
                      ("azimuth_deg", "[-720.0, 0.0]", BAD), ("azimuth_deg", "[-360.0, 360.0]", BAD),
                      ("azimuth_deg", "[nan, 0.0]", BAD), ("phi_deg", "[0.0, 65.0]", BAD), ("phi_deg", "[20.0, 91.0]", BAD),
                      ("phi_deg", "[65.0, 20.0]", BAD), ("phi_deg", "[1e-300, 65.0]", {"ok", "bad"}),
                      ("phi_deg", "[30.0, 30.0]", {"ok", "run"}), ("colour", '"red"', BAD)]:
        dcase(f"attachment.{k} = {v}", sec("attachment", k, v), exp, key=f"attachment.{k}", json_out=True)
    for k, v, exp in [("min_separation", "-1.0", BAD), ("min_separation", "nan", BAD), ("min_separation", "1e308", {"ok", "bad", "run"}),
                      ("min_separation", "inf", BAD), ("force_closure", '"yes"', BAD), ("min_separation", "0.0", {"ok", "bad"})]:
        dcase(f"constraints.{k} = {v}", sec("constraints", k, v), exp, key=f"constraints.{k}", json_out=True,
              rule=no_nonfinite_json)
    for k, v, exp in [("directions", '"cube"', BAD), ("points", "0", BAD), ("points", "2001", BAD),
                      ("points", "1000000000", BAD), ("points", "-5", BAD), ("max_points", "0", BAD),
                      ("axis", "[0.0, 0.0, 0.0]", BAD), ("axis", "[nan, 0.0, 1.0]", BAD),
                      ("points", "1", OK), ("max_points", "18446744073709551615", {"ok", "bad"})]:
        t = sec("objective", k, v)
        if k == "axis":
            t = set_key(t, "objective", "directions", '"hemisphere"')
        dcase(f"objective.{k} = {v}", t, exp, key=f"objective.{k}", json_out=True)
    tasks = lambda s: sec("objective", "directions", '"tasks"').replace("points = 50", f"task = [{s}]")
    for s, exp in [("{ direction = [0.0, 0.0, 0.0] }", BAD), ("{ direction = [1.0, 0.0, 0.0], weight = 0.0 }", BAD),
                   ("{ direction = [1.0, 0.0, 0.0], weight = -1.0 }", BAD), ("{ direction = [1.0, 0.0, 0.0], weight = nan }", BAD),
                   ("{ direction = [nan, 0.0, 0.0] }", BAD), ("{ direction = [1e308, 1e308, 1e308] }", {"ok", "bad"}),
                   ("{ direction = [1.0, 0.0] }", BAD), ("", BAD), ("{ direction = [5e-324, 0.0, 0.0] }", {"ok", "bad"}),
                   ("{ direction = [1.0, 0.0, 0.0], weight = 1e-300 }", {"ok", "bad"})]:
        dcase(f"task {s or '(none)'}", tasks(s), exp, key="objective.task", json_out=True, rule=no_nonfinite_json)
    dcase("task without directions = tasks", D.replace("points = 50", "task = [{ direction = [1.0, 0.0, 0.0] }]"), BAD, key="task")
    for k, v, exp in [("algorithm", '"ga"', BAD), ("algorithm", '"pso"', OK), ("seed", "-1", BAD),
                      ("seed", "18446744073709551616", BAD), ("seed", "18446744073709551615", OK), ("budget", "0", BAD),
                      ("budget", "100001", BAD), ("budget", "-1", BAD), ("budget", "1", OK), ("population", "1", BAD),
                      ("population", "21", BAD), ("population", "0", BAD), ("initial_step", "0.0", BAD),
                      ("initial_step", "1.5", BAD), ("initial_step", "nan", BAD), ("max_budget", "0", BAD),
                      ("max_budget", "10", BAD)]:
        dcase(f"optimizer.{k} = {v}", sec("optimizer", k, v), exp, key=f"optimizer.{k}", json_out=True)
    dcase("budget 2 with max_budget 1e6 and 2000 points", sec("optimizer", "budget", "2").replace("points = 50", "points = 2000"),
          OK, json_out=True)
    # the model
    dcase("[model] preset nope", D.replace('preset = "s3qt"', 'preset = "nope"'), BAD, key="model.preset")
    dcase("[model] tool mass 1e308", D.replace('preset = "s3qt"', 'preset = "s3qt"\ntool = { mass = 1e308 }'), BAD, key="model.tool.mass")
    dcase("[model] gravity 0", D.replace('preset = "s3qt"', 'preset = "s3qt"\ngravity = 0.0'), BAD, key="model.gravity")
    dcase("[model] too heavy to hover", D.replace('preset = "s3qt"', 'preset = "s3qt"\ntool = { mass = 100.0 }'),
          {"ok", "bad", "run"}, json_out=True, rule=no_nonfinite_json)
    dcase("[model] missing", del_section(D, "model"), BAD, key="model")
    dcase("[attachment] missing", del_section(D, "attachment"), BAD, key="attachment")
    dcase("unknown top-level key", D.replace('symmetry = "rotational"', 'symmetry = "rotational"\nsymetry = 1'), BAD, key="symetry")
    dcase("unknown table", D + "\n[objectives]\nx = 1\n", BAD, key="objectives")
    dcase("empty design file", "", BAD, key="model")
    dcase("a scenario as a design file", T.rect, BAD)
    dcase("design file missing", None, BAD)
    dcase("design file /dev/zero", None, BAD, fname="/dev/zero")
    dcase("design file a directory", None, BAD, fname=".")
    dcase("design file a FIFO without writer", None, BAD, fname="df.toml", prep=lambda d: mkfifo(os.path.join(d, "df.toml")))
    dcase("name with ESC / .. (written into the scenario)", D.replace('name = "s3qt-optimized"', 'name = "../\\u001b[2J"'),
          {"ok", "bad"}, out="best.toml", key="name")
    # outputs
    for name, out, exp, prep in [("-o a folder", "odir", BAD, lambda d: os.makedirs(os.path.join(d, "odir"))),
                                 ("-o newdir/", "newdir/", BAD, None),
                                 ("-o under a file", "afile/b.toml", BAD, lambda d: wfile(d, "afile", "x")),
                                 ("-o /dev/null", "/dev/null", OK, None), ("-o /dev/full", "/dev/full", {"bad", "run"}, None),
                                 ("-o FIFO without reader", "f.toml", BAD, lambda d: mkfifo(os.path.join(d, "f.toml"))),
                                 ("-o the design file itself", "d.toml", {"ok", "bad"}, None)]:
        dcase(f"design {name}", D, exp, out=out, prep=prep)
    dcase("-o without --optimize", None, BAD, prep=lambda d: wfile(d, "s.toml", T.rect))
    T.cases[-1]["steps"] = [["SMQT", "design", "s.toml", "-o", "x.toml"]]
    T.cases[-1]["toml"] = False


def design_rule(extra):
    """What `design --optimize -o best.toml` writes on exit 0 is a scenario `check` accepts."""
    def rule(steps, d, subs):
        msgs = []
        if extra:
            m = extra(steps, d, subs)
            if m:
                msgs.append(m)
        if len(steps) > 1 and steps[0]["rc"] == 0 and steps[1]["rc"] != 0:
            msgs.append("design exit 0 but check refuses the best.toml it wrote: " + first_lines(steps[1]["err"], 1)[:200])
        if len(steps) > 1 and steps[0]["rc"] == 3 and "not a valid scenario" in steps[0]["err"] and \
                re.search(r"thrust/weight|gravity|too large|must not be", steps[0]["err"]):
            msgs.append("bad input found only after the search (exit 3, 'not a valid scenario'), not refused before it (2)")
        return "; ".join(msgs) or None
    return rule


def no_nonfinite_json(steps, d, subs):
    r = steps[0]
    if r["rc"] == 0 and r["out"].strip() and json_nonfinite(r["out"]):
        return "NaN/inf in the JSON of a success"
    return None


# ----------------------------------------------------------------------------------------

GENERATORS = [("1-sweep", gen_sweep), ("2-sweep-plot", gen_sweep_plot), ("3-fly", gen_fly),
              ("4-logs", gen_logs), ("5-scenario", gen_scenarios), ("6-args", gen_args),
              ("7-design", gen_design)]


def printable(x):
    return x.encode("unicode_escape").decode("ascii") if isinstance(x, str) else repr(x)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--smqt", required=True, help="the smqt binary under trial")
    ap.add_argument("--out", default="results.json", help="per-case JSON results")
    ap.add_argument("--repo", default=os.environ.get("SMQT_REPO", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")),
                    help="the smqt repository (scenarios/, designs/ are read, never written)")
    ap.add_argument("--work", default=None, help="scratch folder (default: a new temporary one)")
    ap.add_argument("--only", default=None, help="comma-separated surfaces (e.g. 4-logs,5-scenario)")
    ap.add_argument("--filter", default=None, help="run only cases whose name holds this")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder")
    a = ap.parse_args()
    work = a.work or tempfile.mkdtemp(prefix="smqt-hostile-")
    if a.work and os.path.exists(work):
        make_writable(work)
        shutil.rmtree(work)
    os.makedirs(work, exist_ok=True)
    T = Trial(a.smqt, a.repo, work)
    T.make_fixtures()
    only = set(a.only.split(",")) if a.only else None
    for surf, gen in GENERATORS:
        if only is None or surf in only:
            gen(T)
    if a.filter:
        T.cases = [c for c in T.cases if a.filter in c["name"]]
    results = []
    t0 = time.monotonic()
    for i, c in enumerate(T.cases):
        res = T.run_case(i, c)
        rec = dict(id=i, surface=c["surface"], name=c["name"], verdict=res["verdict"], reasons=res["reasons"],
                   input_dir=res.get("dir"),
                   steps=[dict(argv=[printable(x) if len(x) < 300 else printable(x[:120]) + f"...({len(x)} chars)"
                                     for x in s["argv"]],
                               exit=s["rc"], hung=s["hung"], secs=s["secs"],
                               stdout_head=first_lines(s["out"], 6)[:2000], stderr_head=first_lines(s["err"], 8)[:2000])
                          for s in res["steps"]])
        # the input file (first 600 characters) for the record
        for fn in ("study.toml", "flight.toml", "s.toml", "d.toml"):
            p = os.path.join(res.get("dir") or "", fn)
            if res.get("dir") and os.path.isfile(p):
                with open(p, "rb") as f:
                    rec["input_head"] = f.read(600).decode("utf-8", "replace")
                break
        results.append(rec)
        if res["verdict"] != "handled":
            print(f"[{i:03d}] {c['surface']:13s} MISHANDLED {c['name'][:70]!s}: {'; '.join(res['reasons'])[:300]}",
                  file=sys.stderr)
    wall = time.monotonic() - t0
    # summary table
    surfaces = sorted({r["surface"] for r in results})
    print(f"\nhostile-input trial of {a.smqt} ({len(results)} cases, {wall:.0f} s)\n")
    print(f"{'surface':16s} {'cases':>6s} {'mishandled':>11s} {'%':>6s}")
    tot = bad = 0
    for s in surfaces:
        rs = [r for r in results if r["surface"] == s]
        m = sum(r["verdict"] != "handled" for r in rs)
        tot += len(rs)
        bad += m
        print(f"{s:16s} {len(rs):6d} {m:11d} {100.0 * m / len(rs):6.1f}")
    print(f"{'total':16s} {tot:6d} {bad:11d} {100.0 * bad / max(tot, 1):6.1f}")
    with open(a.out, "w") as f:
        json.dump(dict(smqt=a.smqt, cases=len(results), mishandled=bad, wall_s=round(wall, 1),
                       results=results), f, indent=1)
    print(f"\nper-case results: {a.out}")
    if not a.keep and not a.work:
        make_writable(work)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
