<!--
  cgp scene: UR5e + Tesollo DG-5F on the pedestal in front of the table.
  Paths are resolved relative to this file's directory (see base.xml), so it loads from any
  working directory. No keyframe: the home configuration is the custom numeric
  "ur5e_dg5f_home" (actuator order) defined in the robot file.
-->
<mujoco model="ur5e_dg5f_scene">
  <include file="base.xml"/>
  <include file="../robots/ur5e_dg5f.xml"/>
</mujoco>
