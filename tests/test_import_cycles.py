"""No two modules of the package import each other, directly or through others (lazy imports count)."""

from __future__ import annotations

import grimp


def test_no_import_cycles():
    graph = grimp.build_graph("vdub_studio", cache_dir=None)
    cycles = {tuple(sorted((m, x))) for m in graph.modules for x in graph.find_modules_directly_imported_by(m)
              if x != m and graph.chain_exists(importer=x, imported=m)}
    assert sorted(cycles) == []


def _private_pipeline_imports(root) -> list[str]:
    """``file:line`` of every import in ``root`` of a private pipeline module or name."""
    import ast

    out = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("vdub_studio.pipeline"):
                names = node.module.split(".") + [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                names = [p for a in node.names if a.name.startswith("vdub_studio.pipeline") for p in a.name.split(".")]
            else:
                continue
            if any(n.startswith("_") for n in names):
                out.append(f"{path.relative_to(root).as_posix()}:{node.lineno}")
    return out


def test_the_gui_imports_nothing_private_of_the_pipeline(tmp_path):
    from pathlib import Path

    import vdub_studio.gui

    probe = tmp_path / "probe.py"
    probe.write_text("from vdub_studio.pipeline.motion import _transfer\nimport vdub_studio.pipeline._x\n"
                     "from vdub_studio.pipeline.session import Session\n")
    assert _private_pipeline_imports(tmp_path) == ["probe.py:1", "probe.py:2"]
    assert _private_pipeline_imports(Path(vdub_studio.gui.__file__).parent) == []
