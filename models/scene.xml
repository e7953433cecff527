<!--
  Rendering scene of the rig: lights, camera, offscreen buffer and the fixed
  parts of the lab drawing. The physics lives in muscle.xml, included below;
  nothing here has a joint, a mass that matters or a contact, so the scene is
  never simulated: rig/render.py sets its qpos from a Recording
  (magnification * x1, magnification * x) and draws the moving elements
  (springs, dashpot, contractile element, strings, pulley spoke) as user geoms
  between the bodies' sites each frame.

  Layout (world x to the right, z up, camera looking along +y), metres:
    x = 0       muscle origin (wall, "bone")
    0 .. 0.05   parallel group: contractile element (z = +0.016),
                parallel spring kp (z = 0), dashpot B (z = -0.016)
    x = 0.05    contractile node (joint x1)
    0.05..0.10  series spring ki
    x = 0.10    load mass M on its track (joint x)
    x = 0.135   pulley, radius 0.008: the string turns down to the
                external spring ke and the force transducer below it.
-->
<mujoco model="bawa_scene">
  <include file="muscle.xml"/>

  <visual>
    <!-- offscreen buffer: the largest frame rig render can make -->
    <global offwidth="1280" offheight="720" fovy="30"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
    <quality shadowsize="0" offsamples="4"/>
    <rgba haze="1 1 1 1"/>
  </visual>

  <asset>
    <texture name="backdrop" type="2d" builtin="flat" rgb1="0.97 0.97 0.95" width="8" height="8"/>
    <material name="backdrop" texture="backdrop" specular="0" shininess="0" reflectance="0"/>
    <material name="metal" rgba="0.55 0.57 0.60 1" specular="0.2"/>
    <material name="hatch" rgba="0.35 0.35 0.38 1" specular="0"/>
  </asset>

  <default>
    <default class="dressing">
      <geom contype="0" conaffinity="0" group="2" mass="0"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.07 -0.25 0.25" dir="0 0.7 -0.7" diffuse="0.35 0.35 0.35" castshadow="false"/>
    <!-- side view: camera x = world x, camera y = world z, looking along +y -->
    <!-- narrow field (nearly orthographic, like a drawing); rig/render.py sets the distance -->
    <camera name="side" pos="0.08 -0.6 -0.02" xyaxes="1 0 0 0 0 1" fovy="12"/>

    <!-- backdrop 4 cm behind the rig's plane -->
    <geom name="backdrop" class="dressing" type="plane" pos="0.07 0.04 0" zaxis="0 -1 0"
          size="0.5 0.5 0.01" material="backdrop"/>
    <!-- muscle origin: the fixed wall (bone) at x = 0 -->
    <geom name="origin_wall" class="dressing" type="box" pos="-0.004 0 0" size="0.004 0.008 0.028"
          material="hatch"/>
    <!-- track of the load mass, just below its box (half height 0.006) -->
    <geom name="load_track" class="dressing" type="box" pos="0.10 0 -0.0075" size="0.022 0.008 0.0015"
          material="hatch"/>
    <!-- pulley: axle bracket and wheel (the wheel's spoke is drawn per frame) -->
    <geom name="pulley_bracket" class="dressing" type="box" pos="0.135 0.004 -0.024" size="0.0015 0.001 0.016"
          material="hatch"/>
    <geom name="pulley" class="dressing" type="cylinder" pos="0.135 0 -0.008" zaxis="0 1 0"
          size="0.008 0.002" rgba="0.75 0.6 0.35 1"/>
    <!-- force transducer: fixed block under the external spring, 0.143 = pulley x + radius -->
    <geom name="transducer" class="dressing" type="box" pos="0.143 0 -0.070" size="0.009 0.006 0.005"
          rgba="0.25 0.55 0.35 1"/>
    <geom name="transducer_base" class="dressing" type="box" pos="0.143 0 -0.0775" size="0.016 0.008 0.0025"
          material="hatch"/>
  </worldbody>
</mujoco>
