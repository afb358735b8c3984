<!-- cgp demo scene: five rigid primitives dropped onto a table, seen by a fixed
     agent-view camera. Used by `cgp demo`; the robot scenes arrive with the robots. -->
<mujoco model="demo_drop">
  <option timestep="0.002" integrator="implicitfast"/>
  <visual>
    <global offwidth="320" offheight="240"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <default>
    <geom condim="6" friction="0.8 0.02 0.005" solref="0.005 1"/>
  </default>
  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.35 0.35 0.38 1"/>
    <body name="table" pos="0 0 0.375">
      <geom name="table_top" type="box" size="0.4 0.3 0.025" pos="0 0 0.35" rgba="0.55 0.42 0.3 1"/>
      <geom name="table_leg" type="box" size="0.05 0.05 0.35" rgba="0.4 0.3 0.2 1"/>
    </body>
    <body name="box" pos="-0.2 -0.1 1.0" euler="10 20 30">
      <freejoint name="box"/>
      <geom type="box" size="0.04 0.03 0.02" mass="0.1" rgba="0.9 0.2 0.2 1"/>
    </body>
    <body name="ball" pos="0.15 0.1 1.1">
      <freejoint name="ball"/>
      <geom type="sphere" size="0.03" mass="0.05" rgba="0.2 0.6 0.9 1"/>
    </body>
    <body name="capsule" pos="0.0 0.0 1.2" euler="80 0 10">
      <freejoint name="capsule"/>
      <geom type="capsule" size="0.02 0.05" mass="0.08" rgba="0.2 0.8 0.3 1"/>
    </body>
    <body name="cylinder" pos="0.2 -0.12 1.3" euler="0 0 45">
      <freejoint name="cylinder"/>
      <geom type="cylinder" size="0.035 0.03" mass="0.12" rgba="0.9 0.8 0.2 1"/>
    </body>
    <body name="egg" pos="-0.15 0.12 1.4" euler="30 60 0">
      <freejoint name="egg"/>
      <geom type="ellipsoid" size="0.022 0.022 0.03" mass="0.06" rgba="0.95 0.92 0.85 1"/>
    </body>
    <camera name="agentview" pos="0 -1.1 1.3" xyaxes="1 0 0 0 0.6 0.8" fovy="45"/>
  </worldbody>
</mujoco>
