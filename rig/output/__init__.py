"""The output layer: figures, reports and videos of the workflows' results.

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas, so
the user's matplotlib backend is never changed.

* :mod:`.plots` - twitch and frequency-response figures;
* :mod:`.regress_report` - the regression matrix's baseline, table and figure;
* :mod:`.identify_report` - identify.json, report.md and figures;
* :mod:`.bla_figure` - ``bla.png``: the best linear approximation, noise and distortion;
* :mod:`.sweep_report` - a sweep's summary.md and figures;
* :mod:`.reproduce` - the reproduction's figures and report.md;
* :mod:`.render` - offscreen videos (OSMesa/EGL);
* :mod:`.protocol_report` - ``rig protocol``'s figure and text line;
* :mod:`.protocol_recordings` - the lever protocols' runs as Recordings.
"""
