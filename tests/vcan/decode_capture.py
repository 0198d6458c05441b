#!/usr/bin/env python3
"""Decodes a candump log (`candump -L`) with the repo's DBC, independently of the Rust codec.

    decode_capture.py DBC CAPTURE

Uses Python cantools (tests/vcan/run.sh installs it under target/ and sets PYTHONPATH). Prints one
JSON object: every frame in capture order as [time, interface, id, message name, {signal:
physical value}], the frames it could not decode ([line, interface, id, why]: an id the DBC does
not have, a length other than the DBC's) and the signal values outside the DBC's
[minimum|maximum] ([line, message, signal, value]). Exits 0 when it could decode the file (what is wrong in it is the
caller's to judge), 2 when it could not.
"""

import json
import sys


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import cantools
    except ImportError as e:
        print(f"decode_capture.py: cannot import cantools ({e}); PYTHONPATH={sys.path}",
              file=sys.stderr)
        return 2
    db = cantools.database.load_file(argv[1])
    frames, undecodable, out_of_range = [], [], []
    with open(argv[2], encoding="ascii") as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            # (1700000000.123456) vcan0 181#0A00140001
            try:
                stamp, iface, frame = line.split()
                ident, data = frame.split("#", 1)
                t = float(stamp.strip("()"))
                can_id = int(ident, 16)
                payload = bytes.fromhex(data)
            except ValueError:
                print(f"{argv[2]}:{n}: not a candump -L line: {line!r}", file=sys.stderr)
                return 2
            try:
                msg = db.get_message_by_frame_id(can_id)
            except KeyError:
                undecodable.append([n, iface, can_id, "id not in the DBC"])
                continue
            if len(payload) != msg.length:
                undecodable.append(
                    [n, iface, can_id, f"{len(payload)} bytes, the DBC's {msg.name} has {msg.length}"])
                continue
            values = msg.decode(payload, decode_choices=False, scaling=True)
            for sig in msg.signals:
                v = values[sig.name]
                lo, hi = sig.minimum, sig.maximum
                if (lo is not None and v < lo) or (hi is not None and v > hi):
                    out_of_range.append([n, msg.name, sig.name, v])
            frames.append([t, iface, can_id, msg.name, {k: float(v) for k, v in values.items()}])
    json.dump({"cantools": cantools.__version__, "frames": frames, "undecodable": undecodable,
               "out_of_range": out_of_range}, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
