"""Meshcat playback of a trial: the whole subject walking, with its forces and the brace.

One module per job:

- :mod:`pipeline.playback.meshes`: a model's geometry as triangle meshes, decimated for display;
- :mod:`pipeline.playback.scene`: the meshcat scene (bodies, arrows, floor, camera) and its
  animation at the display rate (:func:`animate`, offline or into a live viewer);
- :mod:`pipeline.playback.page`: the standalone page (:func:`write_html`) and its view panel;
- :mod:`pipeline.playback.server`: the live viewer on 127.0.0.1 (:func:`serve`);
- :mod:`pipeline.playback.results`: a results file's trial, arrows and playback
  (:func:`playback_from_results`, ``unloader view``).

Example
-------
>>> import numpy as np, pinocchio as pin
>>> model = pin.buildSampleModelManipulator()
>>> visual = pin.buildSampleGeometryModelManipulator(model)
>>> time = np.linspace(0.0, 1.0, 11)
>>> q = np.outer(time, np.ones(model.nq))
>>> vis = animate(model, visual, time, q, fps=30)
>>> path, size = write_html(vis, "/tmp/unloader_example.html")  # doctest: +SKIP
"""

from pipeline.playback.page import write_html
from pipeline.playback.results import playback_from_results, playback_scene
from pipeline.playback.scene import animate, offline_visualizer
from pipeline.playback.server import serve

__all__ = ["animate", "offline_visualizer", "playback_from_results", "playback_scene", "serve", "write_html"]
