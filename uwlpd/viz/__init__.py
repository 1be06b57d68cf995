"""Pictures: trial frames, calibration overlays and detection sheets, PR plots, synthetic previews.

The one room that draws. It depends on the rest of uwlpd and nothing but the CLI, training and
the demo depend on it (a contract in ``pyproject.toml`` checks this):

- :mod:`uwlpd.viz.images`: mask tint, false colour, captions that fit, :func:`write_png`.
- :mod:`uwlpd.viz.trial`: a frame's color + liquid mask | depth | registered thermal (``uwlpd show``).
- :mod:`uwlpd.viz.calibration`: the calibration overlay and the detection sheet (``uwlpd calibrate``).
- :mod:`uwlpd.viz.pr`: PR curves with matplotlib (the ``viz`` extra), else OpenCV.
- :mod:`uwlpd.viz.rerun_export`: a trial as a rerun recording (``uwlpd export rerun``, the ``rerun`` extra).
- :mod:`uwlpd.viz.synth`: the contact sheet of a synthetic trial (``uwlpd synth preview``).
"""
