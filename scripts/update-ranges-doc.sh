#!/usr/bin/env bash
# Rewrites the range table of docs/scenario.md from `KEY_RANGES`
# (crates/dfmav-scenario/src/ranges.rs), as the test `the_documentation_shows_the_ranges`
# prints it when the two differ.
set -euo pipefail
cd "$(dirname "$0")/.."
table=$(cargo test -q -p dfmav-scenario --lib the_documentation_shows_the_ranges 2>&1 \
    | sed -n '/put this between the markers:/,/^  left/p' | grep '^|' || true)
if [ -z "$table" ]; then
    echo "docs/scenario.md is up to date"
    exit 0
fi
TABLE="$table" python3 - <<'PY'
import os, re
path = "docs/scenario.md"
text = open(path).read()
begin = "<!-- ranges:begin (generated: a test checks it) -->\n"
end = "<!-- ranges:end -->"
head, rest = text.split(begin, 1)
_, tail = rest.split(end, 1)
open(path, "w").write(head + begin + os.environ["TABLE"] + "\n" + end + tail)
PY
echo "docs/scenario.md updated"
