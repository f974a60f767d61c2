"""Compares servod.wire (ctypes) with the Rust layout JSON given as argv[1]
(contract::layout, i.e. include/servod/plant_layout.json): every struct's
size, alignment and iceoryx2 type name, every field's name, order, offset
and size, every constant, code and QoS setting. Prints what differs and
exits 1, or prints a summary and exits 0."""

import ctypes
import json
import sys

from servod import wire


def check(layout: dict) -> list[str]:
    bad = []
    for p in layout["payloads"]:
        cls = getattr(wire, p["c_name"], None)
        if cls is None:
            bad.append(f"{p['c_name']}: missing in servod.wire")
            continue
        for what, got, want in [
            ("size", ctypes.sizeof(cls), p["size"]),
            ("alignment", ctypes.alignment(cls), p["align"]),
            ("type name", cls.type_name(), p["type_name"]),
            ("fields", [f[0] for f in cls._fields_], [f["name"] for f in p["fields"]]),
        ]:
            if got != want:
                bad.append(f"{p['c_name']} {what}: python {got!r}, rust {want!r}")
        for f in p["fields"]:
            d = getattr(cls, f["name"], None)
            if d is None:
                continue
            if (d.offset, d.size) != (f["offset"], f["size"]):
                bad.append(
                    f"{p['c_name']}.{f['name']}: python offset {d.offset} size {d.size}, "
                    f"rust offset {f['offset']} size {f['size']}"
                )
    for c in layout["constants"]:
        if getattr(wire, c["name"], None) != c["value"]:
            bad.append(f"constant {c['name']}: python {getattr(wire, c['name'], None)}, rust {c['value']}")
    for q in layout["qos"]:
        if wire.QOS.get(q["name"].lower()) != q["value"]:
            bad.append(f"qos {q['name']}: python {wire.QOS.get(q['name'].lower())}, rust {q['value']}")
    for s in layout["codes"]:
        cls_name = "".join(w.capitalize() if not w[0].isupper() else w for w in s["name"].split("_"))
        cls = getattr(wire, cls_name, None)
        want = {v["name"]: v["value"] for v in s["values"]}
        got = {m.name: int(m.value) for m in cls} if cls else None
        if got != want:
            bad.append(f"codes {s['name']}: python {got}, rust {want}")
    if wire.ENDIANNESS != layout["endianness"] or sys.byteorder != layout["endianness"]:
        bad.append(f"endianness: python {sys.byteorder}/{wire.ENDIANNESS}, rust {layout['endianness']}")
    return bad


def main() -> int:
    layout = json.load(open(sys.argv[1]))
    bad = check(layout)
    for b in bad:
        print(b)
    if bad:
        return 1
    n_fields = sum(len(p["fields"]) for p in layout["payloads"])
    print(f"{len(layout['payloads'])} structs, {n_fields} fields, {len(layout['codes'])} code sets match")
    return 0


if __name__ == "__main__":
    sys.exit(main())
