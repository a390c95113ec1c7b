"""``drake-vs campaign``: the command (:mod:`.command`), its schema, the fast path, the summary and the plots."""
