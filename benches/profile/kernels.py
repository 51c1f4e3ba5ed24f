#!/usr/bin/env python3
"""Instructions per solver kernel, through the inlining.

The fit kernels are `#[inline(always)]` and compiled into one dispatched function per
instruction set (`cafm_fit`'s `dispatch` module), so callgrind and perf see a single symbol. This script
runs callgrind with per-instruction counts, asks `addr2line -i` for each instruction's
chain of inlined frames, and charges the instruction to the innermost frame whose
function name contains one of the kernel names. Counts, not time: they do not depend on
the machine's load, so two builds compare in any conditions.

    python3 benches/profile/kernels.py --per 2000 -- \\
        target/release/examples/fit_many_profile paper 2000 avx2 1

(`cargo build --release -p cafm-benches --example fit_many_profile` first; release builds
carry line tables.) `--lines cholesky` splits that kernel by source line. Needs valgrind
and binutils' addr2line. Valgrind has no AVX-512, so profile the AVX2 or baseline copy.

`--samples` counts perf's cpu-clock samples (4 kHz) inside the lane kernels (`fit_lanes`,
`exact_group`) instead, and prints nanoseconds per row: time, so it moves with the
machine's load (and sampling in a VM slows the program), but it needs no valgrind and
sees any instruction set.
"""

import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile

KERNELS = (
    # Inlined frames carry their short names: the lane kernels (lanes/) and their scalar
    # namesakes (solver/, linalg.rs, problem.rs) share these.
    "cholesky,build_base,sym_matvec,forward1,forward6,forward8,backward,coef_delta,"
    "curvature,newton_matrix,scaled_gradient,linearize,pose_gradient,newton_step,"
    "shape_step,objective,affine,polar,from_two_rows,estimate,alpha,ResidualKernel,"
    "finish,setup,set_lane,validate_landmarks,cameras,paper,newton,exact_group,fit_lanes"
)


def number(token, previous):
    """A callgrind position: absolute, relative (+n, -n) or repeated (*)."""
    if token == "*":
        return previous
    if token[0] in "+-":
        return previous + int(token, 0)
    return int(token, 0)


def costs(path, binary):
    """Self cost (Ir) per instruction address of `binary` in a callgrind output file."""
    name = os.path.basename(binary)
    per_addr = collections.Counter()
    objects, current, addr, after_call = {}, None, 0, False
    with open(path) as f:
        for line in f:
            if line.startswith(("ob=", "cob=")):
                m = re.match(r"c?ob=\((\d+)\)(?: (.*))?", line.strip())
                if m:
                    if m.group(2):
                        objects[m.group(1)] = m.group(2)
                    if line.startswith("ob="):
                        current = objects.get(m.group(1))
                continue
            if line.startswith("calls="):
                # The next cost line is the call's inclusive cost, not this function's.
                after_call = True
                continue
            if not line or not (line[0].isdigit() or line[0] in "+-*"):
                continue
            fields = line.split()
            addr = number(fields[0], addr)
            if after_call:
                after_call = False
                continue
            if current and os.path.basename(current) == name and len(fields) >= 3:
                per_addr[addr] += int(fields[2])
    return per_addr


def frames(binary, addrs):
    """addr → [(function, file:line), …], innermost first."""
    out = {}
    addrs = list(addrs)
    for i in range(0, len(addrs), 4000):
        text = subprocess.run(
            ["addr2line", "-f", "-i", "-C", "-e", binary, "-a"]
            + [hex(a) for a in addrs[i : i + 4000]],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.splitlines()
        cur, j = None, 0
        while j < len(text):
            if re.fullmatch(r"0x[0-9a-f]+", text[j]):
                cur = int(text[j], 16)
                out[cur] = []
                j += 1
                continue
            out[cur].append((text[j], text[j + 1] if j + 1 < len(text) else "?"))
            j += 2
    return out


ARITH = re.compile(r"v?(add|sub|mul|div|sqrt|min|max|and|andn|or|xor|blendv|cmp)[a-z]*(pd|sd)$")


def classes(binary, addrs):
    """addr → instruction class: f64 arithmetic by width, f64 moves, everything else."""
    lo, hi = min(addrs), max(addrs) + 16
    text = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", "-M", "intel",
         f"--start-address={lo:#x}", f"--stop-address={hi:#x}", binary],
        capture_output=True, text=True, check=True,
    ).stdout
    out = {}
    for line in text.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(\S+)\s*(.*)", line)
        if not m:
            continue
        addr, op, args = int(m.group(1), 16), m.group(2), m.group(3)
        width = "zmm" if "zmm" in args else "ymm" if "ymm" in args else "xmm" if "xmm" in args else ""
        if ARITH.match(op):
            kind = "scalar f64" if op.endswith("sd") else f"{width} f64"
        elif width:
            kind = f"{width} move"
        elif op.startswith("j") or op in ("call", "ret"):
            kind = "branch"
        else:
            kind = "integer"
        out[addr] = kind
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--collect", default="*fit_many_into*", help="callgrind --toggle-collect")
    ap.add_argument("--per", type=int, default=1, help="divide counts by this (rows fitted)")
    ap.add_argument("--kernels", default=KERNELS, help="comma-separated name fragments")
    ap.add_argument("--lines", help="split this kernel by source line")
    ap.add_argument("--keep", help="keep the callgrind output at this path")
    ap.add_argument(
        "--classes", action="store_true",
        help="split each kernel's count by instruction class (objdump's disassembly)",
    )
    ap.add_argument(
        "--samples", action="store_true",
        help="perf cpu-clock time (ns) in the lane kernels instead of callgrind's counts",
    )
    ap.add_argument("command", nargs="+", help="the program and its arguments")
    a = ap.parse_args()
    binary = a.command[0]
    per_addr = samples(binary, a.command) if a.samples else callgrind(binary, a)
    if not per_addr:
        where = "in fit_lanes/exact_group" if a.samples else f"(--collect {a.collect!r})"
        sys.exit(f"nothing of {binary} was collected {where}")
    report(binary, per_addr, a, "ns" if a.samples else "instructions")


SAMPLE_HZ = 4000


def samples(binary, command):
    """cpu-clock samples per instruction address of `binary` (file addresses: symbol
    address plus offset, so a position-independent binary maps too)."""
    syms = {}
    for line in subprocess.run(
        ["nm", "--defined-only", binary], capture_output=True, text=True, check=True
    ).stdout.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1] in "tTwW":
            syms.setdefault(parts[2], int(parts[0], 16))
    per_addr = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        run = subprocess.run(
            ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(SAMPLE_HZ), "-o", data]
            + command,
            capture_output=True, text=True,
        )
        if run.returncode != 0:
            sys.exit(f"perf record failed ({run.returncode}):\n{run.stderr[-2000:]}")
        text = subprocess.run(
            ["perf", "script", "-i", data, "-F", "period,ip,sym,symoff,dso", "--no-demangle"],
            capture_output=True, text=True, check=True,
        ).stdout
    name = os.path.basename(binary)
    for line in text.splitlines():
        m = re.match(r"\s*(\d+)\s+[0-9a-f]+\s+(\S+)\+0x([0-9a-f]+)\s+\((.*)\)", line)
        if m and os.path.basename(m.group(4)) == name and m.group(2) in syms:
            per_addr[syms[m.group(2)] + int(m.group(3), 16)] += int(m.group(1))
    chains = frames(binary, per_addr)
    inside = ("fit_lanes", "exact_group")
    return collections.Counter(
        {
            addr: ns
            for addr, ns in per_addr.items()
            if any(k in f for f, _ in chains.get(addr, []) for k in inside)
        }
    )


def callgrind(binary, a):
    """callgrind's self cost (Ir) per instruction address of `binary`."""
    with tempfile.TemporaryDirectory() as tmp:
        out = a.keep or os.path.join(tmp, "callgrind.out")
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", "--dump-instr=yes",
             f"--callgrind-out-file={out}", f"--toggle-collect={a.collect}"]
            + a.command,
            capture_output=True,
            text=True,
        )
        if run.returncode != 0:
            sys.exit(f"valgrind failed ({run.returncode}):\n{run.stderr[-2000:]}")
        return costs(out, binary)


def report(binary, per_addr, a, unit):
    """Prints `per_addr`'s total and its split by kernel (and instruction class)."""
    chains = frames(binary, per_addr)
    keys = [k for k in a.kernels.split(",") if k]
    total = sum(per_addr.values())
    by_kernel = collections.Counter()
    kinds = classes(binary, per_addr) if a.classes else {}
    by_class = collections.defaultdict(collections.Counter)
    for addr, ir in per_addr.items():
        label = "(not in a kernel)"
        for function, location in chains.get(addr, []):
            hit = next((k for k in keys if k in function), None)
            if hit:
                label = hit
                if hit == a.lines:
                    label += " :" + location.rsplit("/", 1)[-1].split()[0]
                break
        by_kernel[label] += ir
        by_class[label][kinds.get(addr, "?")] += ir
    what = "cpu-clock samples in the lane kernels" if a.samples else f"collected: {a.collect}"
    print(f"{total / a.per:,.0f} {unit} per row in {binary} ({what})")
    for label, ir in by_kernel.most_common(40):
        line = f"{100 * ir / total:6.2f} %  {ir / a.per:>10,.0f}  {label}"
        if a.classes:
            split = ", ".join(
                f"{k} {v / a.per:,.0f}" for k, v in by_class[label].most_common()
            )
            line += f"  ({split})"
        print(line)


if __name__ == "__main__":
    try:
        main()
    except BrokenPipeError:
        sys.exit(0)
