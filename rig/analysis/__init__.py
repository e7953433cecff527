"""The analysis layer: spectra, fits and twitch features of recorded signals.

Plain functions on arrays (SI units); nothing here simulates.

* :mod:`.api` - :func:`rig.frequency_response` and :func:`rig.fit_eq8`;
* :mod:`.response` - the one frequency-response type every estimator returns;
* :mod:`.spectra` - frequency responses (Welch H1, full record);
* :mod:`.lpm` - the local polynomial method (records not at rest; rig identify's);
* :mod:`.lpm_null` - the spread of a lack-of-fit statistic against its noise estimate;
* :mod:`.lpm_null_table` - that spread drawn once on every band size callers use;
* :mod:`.decimation` - block means and the anti-alias filter;
* :mod:`.eq8` - the Eq. (8) form, its linear start and its rates (one order);
* :mod:`.fitting` - Eq. (8) second-order fits;
* :mod:`.paper_way` - the paper's method: rate assignment, the straight lines of
  Figs. 2-3 (Eqs. 10-11, 15) and the exact Eq. (9) fit;
* :mod:`.features` - robust twitch features (peak, time to peak, period);
* :mod:`.line_spectra` - line spectra of a periodic experiment;
* :mod:`.bla` - the best linear approximation, noise and nonlinear distortion;
* :mod:`.lpm2` - the local polynomial method with two inputs (the lever's length and
  stimuli: Hx and Hu with their covariance per line);
* :mod:`.dft` - Fourier transforms of a stimulus train's impulses and of a
  block-averaged force.
* :mod:`.drawing` - the results' figures drawn into given Axes (their ``.plot()``;
  matplotlib imported only when called).
"""
