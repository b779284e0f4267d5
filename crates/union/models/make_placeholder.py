"""Make the placeholder `union.onnx` from an export of the shipped architecture (untrained quality).

    python3 crates/union/models/make_placeholder.py /work/train/python_train/runs/small_export

Copies `union.onnx` and `union_test_vectors.json` from that export folder, drops node names, doc
strings and value_info and renames intermediate tensors to short ids (2.06 MB -> 1.08 MB; the graph,
its initializers' names and its numbers are unchanged), and adds a `placeholder` metadata_props entry
that the Rust side reports. The training issue replaces both files with `export.py`'s output.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import onnx

PLACEHOLDER = (
    "UNTRAINED PLACEHOLDER: the shipped architecture trained 10 epochs on a tiny set "
    "(python_train/runs/small_export); its outputs are meaningless. Replaced by the training issue."
)


def main() -> None:
    src = Path(sys.argv[1])
    here = Path(__file__).resolve().parent
    m = onnx.load(str(src / "union.onnx"))
    keep = {i.name for i in m.graph.input} | {o.name for o in m.graph.output}
    keep |= {t.name for t in m.graph.initializer}
    short: dict[str, str] = {}

    def rename(name: str) -> str:
        if name == "" or name in keep:
            return name
        return short.setdefault(name, f"v{len(short)}")

    for n in m.graph.node:
        n.name, n.doc_string = "", ""
        n.input[:] = [rename(x) for x in n.input]
        n.output[:] = [rename(x) for x in n.output]
    m.doc_string = ""
    del m.graph.value_info[:]
    if not any(p.key == "placeholder" for p in m.metadata_props):
        p = m.metadata_props.add()
        p.key, p.value = "placeholder", PLACEHOLDER
    onnx.checker.check_model(m)
    onnx.save(m, str(here / "union.onnx"))
    shutil.copy(src / "union_test_vectors.json", here / "union_test_vectors.json")
    print(f"wrote {here / 'union.onnx'} ({(here / 'union.onnx').stat().st_size} bytes)")


if __name__ == "__main__":
    main()
