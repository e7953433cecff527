"""The analysis layer: spectra, fits and twitch features of recorded signals.

Plain functions on arrays (SI units); nothing here simulates.

* :mod:`.spectra` - frequency responses (Welch H1, full record);
* :mod:`.fitting` - Eq. (8) second-order fits, straight lines;
* :mod:`.features` - robust twitch features (peak, time to peak, period);
* :mod:`.paper_way` - the paper's straight-line method (Eqs. 10-11);
* :mod:`.line_spectra` - line spectra of a periodic experiment;
* :mod:`.bla` - the best linear approximation, noise and nonlinear distortion.
"""
