"""No two modules of the package import each other, directly or through others (lazy imports count)."""

from __future__ import annotations

import grimp


def test_no_import_cycles():
    graph = grimp.build_graph("vdub_studio", cache_dir=None)
    cycles = sorted({tuple(sorted((m, x))) for m in graph.modules for x in graph.find_modules_directly_imported_by(m)
                     if x != m and graph.chain_exists(importer=x, imported=m)})
    assert cycles == []
