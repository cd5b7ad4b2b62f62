"""The Mitsuba scenes of ``leather-warp render``, shipped in the package as ``leather_warp.scenes``
(data only: ``dashboard.xml``, its ``fragments/`` and the ``dashboard.ply`` panel)."""
