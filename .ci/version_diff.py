"""``pip freeze | python .ci/version_diff.py constraints.txt``: the installed versions that
differ from a constraints file, one line each (``none`` where all match)."""

import sys


def pins(lines):
    out = {}
    for line in lines:
        line = line.strip()
        if "==" in line and not line.startswith("#"):
            name, version = line.split("==", 1)
            out[name.lower().replace("_", "-")] = version
    return out


pinned = pins(open(sys.argv[1]))
now = pins(sys.stdin)
diff = [f"  {k}: {pinned.get(k, '(not pinned)')} -> {v}" for k, v in sorted(now.items())
        if pinned.get(k) != v]
print("\n".join(diff) or "  none")
