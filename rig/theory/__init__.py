"""The theory layer: everything exact that never touches MuJoCo.

* :mod:`.closed_form` - the paper's Eqs. (4)-(22) and the exact network;
* :mod:`.discrete_map` - the exact discrete map of MuJoCo's update;
* :mod:`.discrete_stability` - where that map is stable;
* :mod:`.predict` - predicted twitch error and automatic dt;
* :mod:`.sampled` - the sampled (block-averaged) model that ``rig identify`` fits;
* :mod:`.modal` - its recursion run in the time domain, one first-order filter per mode;
* :mod:`.stimulus_layout` - where a recording's stimuli fall on its samples, and their DFT
  at any delay;
* :mod:`.aliasing` - the aliasing floor of the block-averaged force (the meter's);
* :mod:`.reference` - an independent solution (``solve_ivp``) of the muscle, nonlinear
  variants included, that the engines are held to;
* :mod:`.lever` - the muscle under an imposed length (Hx, Hu from Eq. 1), exact forces and
  work per cycle;
* :mod:`.lever_network` - the lever's network with the node mass (the engine's stepped lever).
* :mod:`.lever_map` - the exact discrete map of MuJoCo's update on the lever, length and
  force mode.
"""
