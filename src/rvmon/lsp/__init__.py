"""``rvmon lsp``: the spec checker in the editor, as a Language Server over stdio (pygls)."""
