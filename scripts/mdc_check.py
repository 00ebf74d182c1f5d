"""The minimal detectable change of `swayfit compare` on unchanged people:
each subject's three repeats of a condition split into two "visits" (the
first two against the third, and the first against the last two), every
condition of a subject compared at once; counts how often a change exceeds
the MDC (5 % aimed at) and how often the ratio's 95 % interval holds 1.

usage: python3 scripts/mdc_check.py BDS_DIR   (the folder of BDS*.txt with
BDSinfoCOP.txt; SWAYFIT_BIN names the binary, default target/debug/swayfit)
"""
import collections
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile

B = sys.argv[1]
info = os.path.join(B, "BDSinfoCOP.txt")
binary = os.environ.get("SWAYFIT_BIN", "target/debug/swayfit")
rows = [r for r in csv.DictReader(open(info), delimiter="\t")]
have = set(f[:-4] for f in os.listdir(B) if f.endswith(".txt") and f.startswith("BDS0"))
by = collections.defaultdict(list)
for r in rows:
    if r["Trial"] in have:
        by[(r["Subject"], r["Vision"], r["Surface"])].append(r["Trial"])
subjects = sorted(set(k[0] for k in by), key=int)
exceed, total, cover = collections.Counter(), collections.Counter(), collections.Counter()
root = tempfile.mkdtemp(prefix="mdc-check-")
for s in subjects:
    cells = {k: sorted(v) for k, v in by.items() if k[0] == s and len(v) == 3}
    if not cells:
        continue
    for split in (0, 1):   # (first two | third), (first | last two)
        shutil.rmtree(root, ignore_errors=True)
        for k, v in cells.items():
            a, b = (v[:2], v[2:]) if split == 0 else (v[:1], v[1:])
            for d, names in (("v1", a), ("v2", b)):
                os.makedirs(f"{root}/{d}", exist_ok=True)
                for n in names:
                    shutil.copy(f"{B}/{n}.txt", f"{root}/{d}/{n}.txt")
        out = subprocess.run([binary, "compare", "--first", f"{root}/v1", "--second", f"{root}/v2",
                              "--subjects", info, "--jobs", "2"], capture_output=True, text=True)
        if out.returncode:
            sys.exit(out.stderr)
        c = json.loads(out.stdout)
        for ch in c["changes"]:
            q = ch["quantity"]
            total[q] += 1
            exceed[q] += ch["exceeds_mdc"] is True
            if ch["lo"] is not None:
                cover[q] += ch["lo"] <= 1 <= ch["hi"]
print("| quantity | comparisons | beyond the MDC | interval holds 1 |")
print("|---|---|---|---|")
for q in total:
    print(f"| {q} | {total[q]} | {exceed[q]} ({100*exceed[q]/total[q]:.1f} %) | {cover[q]} ({100*cover[q]/total[q]:.1f} %) |")
shutil.rmtree(root, ignore_errors=True)
