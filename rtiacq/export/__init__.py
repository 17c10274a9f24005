"""Exporters for every viewer format, each with its reader.

``ptm`` (RTIViewer ``.ptm``), ``rti`` (HSH universal RTI), ``web`` (OpenLIME/Relight
``info.json`` + planes), ``deepzoom`` (tiled planes), ``maps`` (normal map, albedo);
:func:`read_model` opens any of them as a :class:`rtiacq.fit.base.Model`, and
:func:`relight_web` renders one as its viewer does.
"""

from rtiacq.export.reader import read_model, relight_web

__all__ = ["read_model", "relight_web"]
