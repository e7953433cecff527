"""The io layer: recordings and the files they come in.

* :mod:`.recording` - :class:`~rig.io.recording.Recording` (NPZ, CSV);
* :mod:`.nwb` - NWB files (optional extra ``[nwb]``);
* :mod:`.inputs` - ``rig identify``'s inputs: rig files, lab CSVs, TOML manifests;
* :mod:`.lab_nwb` - NWB files from a lab, read as identify inputs.
"""
