"""Output: what a run writes and how it is looked at.

- :mod:`~ddbsc.output.fields`: velocity and energy densities from the exact derivatives of s;
- :mod:`~ddbsc.output.meshes`: the meshes of a frame (region, outline, skeleton, disks);
- :mod:`~ddbsc.output.vtk`: meshes in VTK terms, the VTU format and ``.vtm`` multiblocks;
- :mod:`~ddbsc.output.layout`: the run folder's file names, patterns and cleaning;
- :mod:`~ddbsc.output.energies`: ``energies.csv``;
- :mod:`~ddbsc.output.checkpoint`: ``checkpoint.npz``, what a run resumes from;
- :mod:`~ddbsc.output.summary`: the summary document (``summary.json``);
- :mod:`~ddbsc.output.export`: atomic files, collections, SVG;
- :mod:`~ddbsc.output.writer`: a run's files, in a writer process or inline;
- :mod:`~ddbsc.output.reader`: a run folder read back (frames, summary, energies, sweeps);
- :mod:`~ddbsc.output.render`: pictures, GIF, video and SVG animation of a run folder;
- :mod:`~ddbsc.output.notebook`: states and run folders in memory and in Jupyter.
"""
