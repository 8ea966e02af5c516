"""Output: VTK/PVD/JSON/SVG files of a run (:mod:`~ddbsc.output.export`) and pictures of
them (:mod:`~ddbsc.output.render`)."""
