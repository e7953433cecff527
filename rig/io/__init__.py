"""The io layer: recordings and the files they come in.

Bottom to top (each imports only those before it):

* :mod:`.jsonable` - the one JSON sanitiser (numpy values, non-finite floats as null);
* :mod:`.checks` - what every reader checks: one time-uniformity rule, a
  regular file, a plausible sample interval, the samples and stimuli of an
  input, its load, and the one-line error form;
* :mod:`.identifiable` - what identify refuses that a reader accepts (a flat
  force, a twitch, an implausible stimulus rate, the same data twice);
* :mod:`.labcsv` - a lab's CSV and stimulus-events file, read as text;
* :mod:`.loads` - where each input's load comes from, and the conflicts;
* :mod:`.nwb` - the NWB codec, writing and reading plain arrays and meta
  (optional extra ``[nwb]``);
* :mod:`.manifest` - the TOML manifests of ``rig identify``;
* :mod:`.noise` - measurement noise on a recording, the one rule of ``--noise``;
* :mod:`.recording_files` - the rig's NPZ and CSV codecs and the all-or-nothing write
  (:func:`~rig.io.recording_files.atomic_file`);
* :mod:`.ddf_format` - the ``.ddf`` format's pieces: calibration, the protocol array's
  actions, the list's timing;
* :mod:`.ddf_write` - a ``.ddf`` file written from SI arrays and a protocol (all or nothing);
* :mod:`.ddf` - Aurora Scientific's ``.ddf`` files (DMC v5): read into SI, and written;
* :mod:`.recording_ddf_program` - what a rig recording ran, as a ``.ddf`` protocol array in
  the lab's action names;
* :mod:`.recording_ddf` - a rig recording as a ``.ddf`` trial and back (calibration,
  channels, the ``rig-meta`` comment line);
* :mod:`.recording` - :class:`~rig.io.recording.Recording` (NPZ, CSV, NWB, DDF);
* :mod:`.input_recording` - :class:`~rig.io.input_recording.InputRecording`, one
  recording to identify from (arrays, a simulation, a lever's length channel);
* :mod:`.input_checks` - an input's length channel, block averaging and periodic design,
  checked;
* :mod:`.inputs` - ``rig identify``'s readers: rig files, lab CSVs, NWB files,
  manifests.
"""
