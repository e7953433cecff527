<!--
  Visco-elastic muscle model of Bawa, Mannard & Stein (1976), Biol. Cybernetics
  22:139-145, Fig. 1, as a MuJoCo model. The physics of the rig lives in this one
  file; models/scene.xml includes it for rendering.

  Units: SI throughout (N, m, s, kg). The numbers below are the plantaris preset
  at the default timestep; the driver (rig/model.py) sets every value from the
  user's Muscle and Load through MjSpec, so there is one model, not a file per
  condition.

  Coordinates (both sliders along world x, both children of the world body so
  that clamping the load for the isometric condition leaves node 1 free):
    joint x1 = x1, length change of the parallel group (contractile node)
    joint x  = x = x1 + x2, length change of the whole muscle (load node)
  so the series spring's length change is x2 = x - x1. Lengthening is +x,
  shortening is -x (the paper's sign convention).

  element            MuJoCo element                      paper  value here
  -----------------  ----------------------------------  -----  --------------------------
  series spring      tendon ki_series   (x - x1)         ki     220 g/mm = 2157.46 N/m
  parallel spring    tendon kp_parallel (x1)             kp      90 g/mm =  882.60 N/m
  dashpot            tendon B_dashpot   (x1), damping    B      4.1 g*s/mm = 40.207 N*s/m
  active state       actuator active_state on x1         C, beta  gain C = 300 g = 2.942 N,
                       filterexact, timeconst 1/beta              1/beta = 1/13.053 s
  external spring    tendon ke_external (x)              ke      66 g/mm =  647.24 N/m
  external damping   tendon D_external  (x), damping     D        0
  load mass          body load (inertial mass)           M        0 (pure elastic load)

  Force balance (the paper's Eqs. 1 and 2, plus the node masses m1 and m2):
    m1*x1'' + B*x1' + kp*x1 + C*a = ki*(x - x1)        (node 1)
    m2*x''  + D*x'  + ke*x  + ki*(x - x1) = 0          (node 2)
  where a is the actuator's activation (active state in units of impulses):
  each stimulus adds exactly 1 to a, which decays as exp(-beta*t), so C*a is
  the paper's C*exp(-beta*t) summed over stimuli. The actuator's gear -1 makes
  its force C*a a tension (shortening force on x1).

  Node masses. The paper's nodes are massless, but every moving MuJoCo body
  needs a positive mass. The driver gives each node the mass
      m_node = k_node * dt**2,
  k_node being the sum of the stiffnesses attached to it (node 1: ki + kp;
  node 2: ki + ke), i.e. the node's own natural frequency sqrt(k_node/m_node)
  is 1/dt. Semi-implicit Euler is stable for omega*dt < 2, so this is the
  lightest node the integrator carries with a margin of 2, and the error the
  mass causes (a ringing of amplitude ~ velocity jump * dt) falls with dt like
  the integration error itself. The load node carries max(M, m_node): real
  inertial loads are simulated exactly. Here (plantaris, dt = 2e-5 s):
      m1 = (2157.46 + 882.60) N/m * (2e-5 s)**2 = 1.216e-6 kg
      m2 = (2157.46 + 647.24) N/m * (2e-5 s)**2 = 1.122e-6 kg
  rig.closed_form.network_tf gives the exact transfer function of this massive
  network, so engine-vs-theory errors split into integration error and the
  error of the massless idealisation.

  Integrator: implicitfast treats the dashpot B (tendon damping) implicitly,
  which keeps the tiny node 1 (m1/B ~ 3e-8 s) stable; springs are explicit.
-->
<mujoco model="bawa_muscle">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-5" integrator="implicitfast" gravity="0 0 0">
    <!-- No contacts in this model; autoreset off so that divergence is seen
         as non-finite state and reported by the driver, not silently reset. -->
    <flag contact="disable" autoreset="disable"/>
  </option>

  <default>
    <default class="node">
      <joint type="slide" axis="1 0 0" limited="false"/>
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="element">
      <tendon rgba="0.8 0.8 0.8 1"/>
    </default>
  </default>

  <worldbody>
    <body name="contractile_node" pos="0.05 0 0" childclass="node">
      <!-- mass = (ki + kp) * dt^2, see the header -->
      <inertial pos="0 0 0" mass="1.216e-6" diaginertia="1e-12 1e-12 1e-12"/>
      <joint name="x1"/>
      <geom name="contractile_node_marker" type="sphere" size="0.002" rgba="0.9 0.6 0.1 1"/>
    </body>
    <body name="load" pos="0.10 0 0" childclass="node">
      <!-- mass = max(M, (ki + ke) * dt^2), see the header -->
      <inertial pos="0 0 0" mass="1.122e-6" diaginertia="1e-12 1e-12 1e-12"/>
      <joint name="x"/>
      <geom name="load_marker" type="box" size="0.006 0.006 0.006" rgba="0.2 0.4 0.9 1"/>
    </body>
  </worldbody>

  <tendon>
    <!-- Fixed tendons act on the joint coordinates; springlength 0 = rest at x = x1 = 0. -->
    <fixed name="ki_series" class="element" stiffness="2157.46" springlength="0">
      <joint joint="x" coef="1"/>
      <joint joint="x1" coef="-1"/>
    </fixed>
    <fixed name="kp_parallel" class="element" stiffness="882.60" springlength="0">
      <joint joint="x1" coef="1"/>
    </fixed>
    <fixed name="B_dashpot" class="element" damping="40.207">
      <joint joint="x1" coef="1"/>
    </fixed>
    <fixed name="ke_external" class="element" stiffness="647.24" springlength="0">
      <joint joint="x" coef="1"/>
    </fixed>
    <fixed name="D_external" class="element" damping="0">
      <joint joint="x" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- act' = (u - act)*beta, integrated exactly (filterexact); force = C*act;
         gear -1: the force shortens x1. ctrl is unbounded by design: one step
         of u = 1/(1 - exp(-beta*dt)) adds exactly 1 to act. -->
    <general name="active_state" joint="x1" gear="-1" dyntype="filterexact"
             dynprm="0.076609" gaintype="fixed" gainprm="2.94200" biastype="none"/>
  </actuator>

  <sensor>
    <jointpos name="length_x1" joint="x1"/>
    <jointpos name="length_x" joint="x"/>
    <actuatorfrc name="active_force" actuator="active_state"/>
  </sensor>
</mujoco>
