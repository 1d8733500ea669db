"""truck-bench view: the diagnosis on the bus, live in a browser (docs/view.md).

A node like any other: it listens to the bus through the DBC (state.ViewState), or plays
a log (source.LogPlayer), and serves a Bokeh page on 127.0.0.1 (server). Off-board: no
on-board package imports it.
"""
