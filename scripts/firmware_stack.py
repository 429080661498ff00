#!/usr/bin/env python3
"""The deepest stack a Cortex-M image can reach from one symbol, by its disassembly.

Usage: firmware_stack.py OBJDUMP_OUTPUT ROOT

Reads `arm-none-eabi-objdump -d` output (not demangled: `-C` names hold `<` and `>`), takes
each function's frame from its prologue (`push`/`stmdb sp!` registers, `vpush` registers,
`sub sp, #N`), follows every direct branch (`bl`, `b`, their `.n` and `.w` forms, conditional forms) to another
function, and prints `stack_bound=BYTES` (ROOT's frame plus the deepest chain of callee
frames) and that chain, one function a line with its frame. Exits 1 if the bound is not
sound for this image: a call or jump through a register (`blx rN`, `bx rN`, which it
cannot follow), a callee missing from the listing, a cycle
in the call graph (recursion), or a stack adjustment by a register (a frame whose size
depends on data); 2 if ROOT is not in the image.
"""

import re
import sys

HEADER = re.compile(r"^([0-9a-f]+) <(.+)>:$")
BRANCH = re.compile(
    r"^\s*[0-9a-f]+:\s+(?:bl|b|b[a-z]{2})(?:\.[nw])?\s+[0-9a-f]+ <([^>+]+)(?:\+0x[0-9a-f]+)?>"
)
PUSH = re.compile(r"^\s*[0-9a-f]+:\s+(?:push(?:\.w)?|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}")
VPUSH = re.compile(r"^\s*[0-9a-f]+:\s+vpush(?:\.\d+)?\s*\{([^}]*)\}")
SUB_IMM = re.compile(r"^\s*[0-9a-f]+:\s+sub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")
SUB_REG = re.compile(r"^\s*[0-9a-f]+:\s+sub(?:\.w)?\s+sp,\s*(?:sp,\s*)?(?:r\d+|ip|lr)")
JUMP_REGISTER = re.compile(r"^\s*[0-9a-f]+:\s+(?:blx|bx)\s+(?:r\d+|ip|lr)")


def register_count(listing: str) -> int:
    """Registers in `{r4, r5, r7, lr}` or `{d8-d15}` (a d register is two words)."""
    words = 0
    for part in (p.strip() for p in listing.split(",")):
        if not part:
            continue
        width = 2 if part.startswith("d") else 1
        if "-" in part:
            first, last = (int(re.sub(r"\D", "", x)) for x in part.split("-"))
            words += width * (last - first + 1)
        else:
            words += width
    return words


class Listing:
    """A disassembly's functions: each one's frame, direct callees, and what makes a static
    bound of its stack unsound (a call through a register, a stack adjustment by a register)."""

    def __init__(self) -> None:
        self.frame: dict[str, int] = {}
        self.calls: dict[str, set[str]] = {}
        self.unsound: dict[str, str] = {}
        # Calls and jumps through a register other than a return (`bx lr`), per function.
        self.indirect: dict[str, int] = {}


def parse(path: str) -> Listing:
    """Reads `arm-none-eabi-objdump -d` output (shared with firmware_calls.py)."""
    listing = Listing()
    current = None
    with open(path, encoding="utf-8", errors="replace") as text:
        for line in text:
            header = HEADER.match(line)
            if header:
                current = header.group(2)
                listing.frame[current] = 0
                listing.calls[current] = set()
                continue
            if current is None:
                continue
            if m := PUSH.match(line):
                listing.frame[current] += 4 * register_count(m.group(1))
            elif m := VPUSH.match(line):
                listing.frame[current] += 4 * register_count(m.group(1))
            elif m := SUB_IMM.match(line):
                listing.frame[current] += int(m.group(1))
            elif SUB_REG.match(line):
                listing.unsound[current] = "a stack adjustment by a register"
            elif (m := BRANCH.match(line)) and m.group(1) != current:
                listing.calls[current].add(m.group(1))
            if JUMP_REGISTER.match(line) and not line.rstrip().endswith("lr"):
                # A call (`blx rN`) or a tail call (`bx rN`) the listing cannot follow.
                listing.unsound[current] = "a call or jump through a register"
                listing.indirect[current] = listing.indirect.get(current, 0) + 1
    return listing


def main() -> int:
    path, root = sys.argv[1:3]
    listing = parse(path)
    frame, calls, unsound = listing.frame, listing.calls, listing.unsound
    if root not in frame:
        print(f"firmware_stack: {root} is not in the image", file=sys.stderr)
        return 2
    # Deepest chain by depth-first search, iteratively (the call graph is a DAG when sound).
    deepest: dict[str, tuple[int, str | None]] = {}
    on_path: set[str] = set()
    stack = [(root, iter(sorted(calls.get(root, ()))))]
    on_path.add(root)
    cycle = None
    while stack:
        name, callees = stack[-1]
        advanced = False
        for callee in callees:
            if callee in on_path:
                cycle = cycle or f"{name} -> {callee}"
                continue
            if callee not in deepest:
                on_path.add(callee)
                stack.append((callee, iter(sorted(calls.get(callee, ())))))
                advanced = True
                break
        if advanced:
            continue
        stack.pop()
        on_path.discard(name)
        best = max(
            ((deepest[c][0], c) for c in calls.get(name, ()) if c in deepest),
            default=(0, None),
        )
        deepest[name] = (frame.get(name, 0) + best[0], best[1])
    print(f"stack_bound={deepest[root][0]}")
    name: str | None = root
    while name is not None:
        print(f"{frame.get(name, 0):6d} {name}")
        name = deepest[name][1]
    failed = 0
    reached = set(deepest)
    for name in sorted(reached - set(frame)):
        print(f"firmware_stack: {name} is called but not in the listing: the bound does not hold",
              file=sys.stderr)
        failed = 1
    for name in sorted(reached & set(unsound)):
        print(f"firmware_stack: {name} has {unsound[name]}: the bound does not hold",
              file=sys.stderr)
        failed = 1
    if cycle:
        print(f"firmware_stack: recursion ({cycle}): the bound does not hold", file=sys.stderr)
        failed = 1
    return failed


if __name__ == "__main__":
    sys.exit(main())
