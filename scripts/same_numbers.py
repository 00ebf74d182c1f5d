"""Whether two JSON files hold the same structure and text, and numbers equal
to a relative tolerance. usage: same_numbers.py A B RTOL (exit 1, with the
first difference, when not)."""

import json
import sys


def same(a, b, rtol, path="$"):
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            d = same(a[k], b[k], rtol, f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} vs {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b)):
            d = same(x, y, rtol, f"{path}[{i}]")
            if d:
                return d
        return None
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if abs(a - b) <= rtol * max(abs(a), abs(b)):
            return None
        return f"{path}: {a} vs {b}"
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def main():
    a, b, rtol = sys.argv[1], sys.argv[2], float(sys.argv[3])
    with open(a) as fa, open(b) as fb:
        d = same(json.load(fa), json.load(fb), rtol)
    if d:
        print(f"differ at {d}")
        sys.exit(1)


if __name__ == "__main__":
    main()
