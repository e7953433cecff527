"""The workflows layer: the experiments the commands run.

* :mod:`.experiments` - a twitch and a frequency response, with their results;
* :mod:`.trains` - a random train's condition and silent tail;
* :mod:`.prepared` - ``rig.twitch`` and ``rig.response``: checked, then run;
* :mod:`.periodic_checks` - the periodic design's periods and realisations, checked;
* :mod:`.twitch_timing` - a twitch's result with the lab's timing table;
* :mod:`.verify` - the engine against the closed form;
* :mod:`.regress` - the engine against the exact discrete map (regression matrix);
* :mod:`.regress_lever` - the regression matrix's lever cells (length and force mode);
* :mod:`.regress_results` - the regression matrix's tolerance, muscles and results;
* :mod:`.reproduce` - the paper's Figs. 2-5, Table 1 and Partridge's experiment;
* :mod:`.linearity` - the periodic response experiment (``rig response --periods
  --realisations``): how linear is it;
* :mod:`.sweep` - grids and Monte Carlo studies on Dask (``rig sweep``).
"""
