"""Sphinx extension: the scenario reference generated from the schema (work in progress)."""


def setup(app):
    return {"version": "0.1", "parallel_read_safe": True}
