#!/usr/bin/env python3
"""Functions reachable from one symbol in a Cortex-M image, by its disassembly.

Usage: firmware_calls.py OBJDUMP_OUTPUT ROOT [FORBIDDEN ...]

Reads `arm-none-eabi-objdump -d` output, follows every direct branch (`bl`, `b`, their `.n` and `.w`
forms, and conditional forms) from ROOT to another function, and prints the reachable functions, one a
line. Exits 1 if any reachable C-ABI function (a name starting `__`, as the compiler's
soft-float routines are) contains a FORBIDDEN string (listing those on stderr), 2 if ROOT is not in the image. Calls through a register (`blx rN`) are not followed;
the flight computer's tick makes none (it is generic code with no trait objects or function
pointers), and the check says so if it finds one.
"""

import sys

from firmware_stack import parse


def main() -> int:
    path, root, *forbidden = sys.argv[1:]
    listing = parse(path)
    calls = listing.calls
    indirect = listing.indirect
    if root not in calls:
        print(f"firmware_calls: {root} is not in the image", file=sys.stderr)
        return 2
    seen = {root}
    todo = [root]
    while todo:
        for callee in calls.get(todo.pop(), ()):
            if callee not in seen:
                seen.add(callee)
                todo.append(callee)
    for name in sorted(seen):
        print(name)
    through_register = sorted(name for name in seen if name in indirect)
    if through_register:
        print(f"firmware_calls: calls through a register in {through_register}, not followed",
              file=sys.stderr)
    # The soft-float routines are C-ABI symbols (`__aeabi_dadd`, `__adddf3`, `__extendsfdf2`):
    # match only unmangled `__` names, never Rust-mangled ones (`_ZN...17h<hash>E`, `_R...`),
    # whose hash can contain a pattern such as `df3` by chance.
    bad = sorted(
        name
        for name in seen
        if name.startswith("__") and any(p in name for p in forbidden)
    )
    if bad:
        print(f"firmware_calls: reachable from {root}: {' '.join(bad)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
