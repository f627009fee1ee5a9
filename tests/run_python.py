"""Reference verdicts from CPython: python3 run_python.py PREDICATE.py POINTS.bin OUT.bin

POINTS.bin holds little-endian f64 (x, y, z) triples; OUT.bin gets one verdict byte per
point with the guest's codes (0 allowed, 1 forbidden, 2 raised, 3 not a real bool).
Prints the bounding box as six float.hex() values, "none", or "error".
"""
import struct
import sys


def main():
    src_path, points_path, out_path = sys.argv[1:4]
    src = open(src_path).read()
    g = {"__name__": "predicate"}
    exec(compile(src, src_path, "exec"), g)
    preds = sorted(k for k, v in g.items() if k.startswith("is_in_constraints_") and callable(v))
    pred = g[preds[0]]
    data = open(points_path, "rb").read()
    n = len(data) // 24
    out = bytearray(n)
    for i, (x, y, z) in enumerate(struct.iter_unpack("<3d", data)):
        try:
            v = pred(x, y, z)
        except Exception:
            out[i] = 2
            continue
        out[i] = (1 if v else 0) if type(v) is bool else 3
    open(out_path, "wb").write(bytes(out))
    bbox = g.get("get_bounding_box_" + preds[0][len("is_in_constraints_"):])
    if bbox is None:
        print("none")
        return
    try:
        b = bbox()
        vals = []
        for v in b:
            if type(v) is bool or not isinstance(v, (int, float)):
                raise TypeError
            vals.append(float(v).hex())
        print(" ".join(vals) if len(vals) == 6 else "error")
    except Exception:
        print("error")


main()
