<!--
  cgp scene: Franka Panda + Allegro V4 hand with four Digit360 fingertips, on the pedestal in
  front of the table. Paths are resolved relative to this file's directory (see base.xml), so
  it loads from any working directory. No keyframe: the home configuration is the custom
  numeric "panda_allegro_home" (actuator order) defined in the robot file.
-->
<mujoco model="panda_allegro_scene">
  <include file="base.xml"/>
  <include file="../robots/panda_allegro.xml"/>
</mujoco>
