"""The model layer: units, parameters, stimulus trains and the MJCF builder.

The bottom of the rig: everything else imports from here, and nothing here
imports from the layers above.

* :mod:`.units` - SI inside, the paper's units (g weight, mm, s) at the edges;
* :mod:`.params` - :class:`~rig.model.params.Muscle`, :class:`~rig.model.params.Load`, presets;
* :mod:`.stimulus` - Poisson, regular and single stimulus trains;
* :mod:`.builder` - ``models/muscle.xml`` with the parameters written in (MjSpec);
* :mod:`.compat` - the MuJoCo versions supported;
* :mod:`.limits` - what the engine can carry (node masses, accelerations, memory);
* :mod:`.nonlinearity` - the nonlinear variants (:class:`~rig.model.nonlinearity.Nonlinearity`),
  built from MuJoCo's own elements;
* :mod:`.polynomial` - the variants' polynomial force laws: where they keep their sign,
  their steepest slope;
* :mod:`.periodic` - periodic Poisson designs: M trains of period T, each played P times;
* :mod:`.lever` - the lever model: a mocap lever and ki as a spatial tendon (length control).
"""
