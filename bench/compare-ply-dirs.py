#!/usr/bin/env python3
"""bench/compare-ply-dirs.py — do two folders of PLY files hold the same meshes?

    bench/compare-ply-dirs.py OLD_DIR NEW_DIR

Every *.ply in either folder must be in both, with equal data after `end_header` and equal
headers once trailing spaces of each header line are dropped (the padding of write_ply's fixed-
length header, operators/formats/ply_format.h). Prints one line per difference and a summary;
exits 1 if any file differs, 0 otherwise.
"""
import pathlib
import sys


def split(path):
    data = path.read_bytes()
    end = data.find(b"end_header\n")
    if end < 0:
        return None, None
    end += len(b"end_header\n")
    lines = [line.rstrip(b" ") for line in data[:end].split(b"\n")]
    return b"\n".join(lines), data[end:]


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    old, new = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    names = sorted({p.name for p in old.glob("*.ply")} | {p.name for p in new.glob("*.ply")})
    bad = 0
    for name in names:
        a, b = old / name, new / name
        if not a.exists() or not b.exists():
            print(f"{name}: only in {new if b.exists() else old}")
            bad += 1
            continue
        (ha, da), (hb, db) = split(a), split(b)
        if ha is None or hb is None or ha != hb or da != db:
            print(f"{name}: {'header' if ha != hb else 'data'} differs")
            bad += 1
    print(f"{len(names)} files, {bad} differ")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
