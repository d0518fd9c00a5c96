#!/usr/bin/env python3
"""The largest part of a checkpoint record that is not a compressed payload, over every .rfck
file under the given directories: a stream record's whole body (names, port, header), and a
chunk record's body less its zstd frame (stream index, kind, sizes). The reader allows 64 KiB
for it (engine/stream_checkpoint.cpp, kRecordNamesBytes); this says how much real runs use.

    python3 bench/checkpoint-record-sizes.py WORK_DIR...
"""
import glob
import os
import struct
import sys


def records(data):
    """(type, body) of each record after the 8-byte file header, up to the end record."""
    pos = 8
    while pos + 5 <= len(data):
        kind = chr(data[pos])
        length = struct.unpack_from('<I', data, pos + 1)[0]
        yield kind, data[pos + 5: pos + 5 + length]
        if kind == 'E':
            return
        pos += 5 + length + 4  # prefix, body, CRC


def main(roots):
    if not roots:
        sys.exit(__doc__)
    largest = {'S': (0, ''), 'C': (0, '')}
    files = 0
    for root in roots:
        for path in glob.glob(os.path.join(root, '**', '*.rfck'), recursive=True):
            with open(path, 'rb') as f:
                data = f.read()
            if data[:4] != b'RFCK':
                continue
            files += 1
            for kind, body in records(data):
                if kind == 'S':
                    part = len(body)
                elif kind == 'C':
                    kind_length = struct.unpack_from('<I', body, 4)[0]
                    frame = struct.unpack_from('<Q', body, 8 + kind_length + 8)[0]
                    part = len(body) - frame
                else:
                    continue
                if part > largest[kind][0]:
                    largest[kind] = (part, path)
    print(f'{files} checkpoint files')
    for kind, name in (('S', 'stream'), ('C', 'chunk')):
        part, path = largest[kind]
        print(f'{name} records: at most {part} bytes besides the payload ({path or "none"})')


if __name__ == '__main__':
    main(sys.argv[1:])
