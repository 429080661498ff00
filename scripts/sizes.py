#!/usr/bin/env python3
"""Functions and modules over the size the style asks for (issue 17, item 7): every `fn` of the
production code (not tests, benches or examples) over 100 lines, and every module over 600 lines
before its `#[cfg(test)]`. Brace matching by indentation: a function ends at the first line that
is its indentation and `}`. Run from the project root: `python3 scripts/sizes.py`."""
import re,os,sys
rows=[];mods=[]
for root,dirs,files in os.walk('.'):
    if '/target' in root or '/.venv' in root or root.startswith('./target') or '/.git' in root: continue
    for f in files:
        if not f.endswith('.rs'): continue
        p=os.path.join(root,f)
        lines=open(p,encoding='utf-8',errors='replace').read().split('\n')
        # module size before tests
        end=len(lines)
        for k,l in enumerate(lines):
            if l.startswith('#[cfg(test)]'):
                end=k;break
        if '/tests/' not in p and '/benches/' not in p and '/examples/' not in p:
            mods.append((end,p))
        for k,l in enumerate(lines[:end]):
            m=re.match(r'^(\s*)(pub(\([\w:]+\))? )?(const )?(unsafe )?fn (\w+)',l)
            if not m: continue
            ind=m.group(1)
            for j in range(k+1,len(lines)):
                if lines[j]==ind+'}':
                    rows.append((j-k+1,p,m.group(6)));break
rows=[r for r in rows if '/tests/' not in r[1] and '/benches/' not in r[1] and '/examples/' not in r[1]]
rows.sort(reverse=True); mods.sort(reverse=True)
print("functions over 100 lines:",sum(1 for r in rows if r[0]>100))
for r in rows[:16]: print(*r)
print("modules over 600 lines (before tests):",sum(1 for m in mods if m[0]>600))
for m in mods[:10]: print(*m)
