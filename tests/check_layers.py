#!/usr/bin/env python3
"""The library's layering (docs/DESIGN.md): a folder of lib/vdbc/ (with its subfolders) includes only
from the folders before it in ORDER (and from itself). Exit 1, naming each include that breaks the rule."""
import os, re, sys

ORDER = ['core', 'scene', 'io', 'integrate', 'access', 'skip', 'render', 'compare', 'report', 'pipeline',
         'diff', 'sequence', 'bench', 'cli']
root = os.path.join(sys.argv[1] if len(sys.argv) > 1 else '.', 'lib', 'vdbc')
include = re.compile(r'#include\s+[<"]vdbc/([a-z_]+)/')
bad = []
for folder in sorted(os.listdir(root)):
    path = os.path.join(root, folder)
    if not os.path.isdir(path):
        continue
    if folder not in ORDER:
        bad.append('%s/: a folder missing from ORDER in tests/check_layers.py' % folder)
        continue
    allowed = set(ORDER[:ORDER.index(folder) + 1])
    for sub, _, names in sorted(os.walk(path)):
        for name in sorted(names):
            if not name.endswith(('.h', '.cpp')):
                continue
            rel = os.path.relpath(os.path.join(sub, name), root)
            with open(os.path.join(sub, name)) as f:
                for n, line in enumerate(f, 1):
                    m = include.match(line.strip())
                    if m and m.group(1) not in allowed:
                        bad.append('%s:%d includes vdbc/%s/' % (rel, n, m.group(1)))
for b in bad:
    print('layering: ' + b)
print('layering: %d violations' % len(bad))
sys.exit(1 if bad else 0)
