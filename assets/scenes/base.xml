<!--
  cgp shared scene base: physics options, rendering settings, floor, lights, robot pedestal,
  table and the agent-view camera. Included by every robot / task scene, e.g.

    <mujoco model="...">
      <include file="base.xml"/>
      <include file="../robots/ur5e_dg5f.xml"/>
      ... task objects ...
    </mujoco>

  Include paths are resolved by MuJoCo relative to the directory of the MAIN (top-level) file
  first (then relative to the including file), not the working directory, so a scene in
  assets/scenes/ can be loaded by path from anywhere.

  Angles: RADIANS. compiler/angle is global in MuJoCo: this file and both robot files set
  angle="radian", so every euler/axisangle in a scene that includes them is read in radians.

  World layout (m): the robot root body sits at (0, 0, 0.75) on the pedestal (x, y in
  [-0.15, 0.15]); the table top surface is at z = 0.75, centred at x = 0.55, y = 0
  (x 0.25..0.85, y -0.45..0.45). The `table` body origin is ON the top surface, so moving the
  body in z moves the table top (table-height randomisation).
-->
<mujoco model="cgp_base">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"/>
  </visual>

  <statistic center="0.4 0 0.9" extent="1.2"/>

  <asset>
    <texture name="cgp_floor_tex" type="2d" builtin="checker" rgb1="0.32 0.33 0.36" rgb2="0.26 0.27 0.30" width="256" height="256"/>
    <material name="cgp_floor" texture="cgp_floor_tex" texrepeat="6 6" reflectance="0"/>
    <material name="cgp_table" rgba="0.62 0.5 0.38 1"/>
    <material name="cgp_table_leg" rgba="0.4 0.32 0.24 1"/>
    <material name="cgp_pedestal" rgba="0.3 0.3 0.32 1"/>
  </asset>

  <worldbody>
    <light name="cgp_key" type="directional" pos="1 -1 3" dir="-0.3 0.3 -1" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1" castshadow="false"/>
    <light name="cgp_fill" type="directional" pos="-1 1 3" dir="0.4 -0.2 -1" diffuse="0.25 0.25 0.25" specular="0 0 0" castshadow="false"/>

    <geom name="floor" type="plane" size="3 3 0.1" material="cgp_floor"/>

    <!-- robot pedestal: top at z = 0.75 -->
    <geom name="pedestal" type="box" size="0.15 0.15 0.375" pos="0 0 0.375" material="cgp_pedestal"/>

    <!-- table: body origin on the top surface -->
    <body name="table" pos="0.55 0 0.75">
      <geom name="table_top" type="box" size="0.3 0.45 0.02" pos="0 0 -0.02" material="cgp_table"/>
      <geom name="table_leg_1" type="box" size="0.025 0.025 0.355" pos="0.25 0.4 -0.395" material="cgp_table_leg"/>
      <geom name="table_leg_2" type="box" size="0.025 0.025 0.355" pos="0.25 -0.4 -0.395" material="cgp_table_leg"/>
      <geom name="table_leg_3" type="box" size="0.025 0.025 0.355" pos="-0.25 0.4 -0.395" material="cgp_table_leg"/>
      <geom name="table_leg_4" type="box" size="0.025 0.025 0.355" pos="-0.25 -0.4 -0.395" material="cgp_table_leg"/>
    </body>

    <!-- agent view: from the front-right of the table, framed on the workspace (every task's
         object area, x 0.45-0.68, y -0.12-0.28 m, and the hand above it): aimed at
         (0.57, 0.06, 0.87) from 0.62 m, fovy 45. A box-flip box spans about 10 px of the
         160-px view (75 px of area; 6 px and 24 px with the earlier, wider view) -->
    <camera name="agentview" pos="0.976 -0.309 1.158" xyaxes="0.6727 0.7399 0 -0.3438 0.3125 0.8855" fovy="45"/>
  </worldbody>
</mujoco>
