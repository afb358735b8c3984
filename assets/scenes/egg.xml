<!--
  cgp task scene `egg` (fragile egg grasping): UR5e + DG-5F at the table with one fragile egg
  (assets/objects/egg.xml: 8 welded convex fragments that fall apart when the task breaks the
  welds). The task places the egg on its side on the table at reset (position, yaw and roll
  randomised); the pose written in the object file is only the model's qpos0.
-->
<mujoco model="cgp_egg_scene">
  <include file="base.xml"/>
  <include file="../robots/ur5e_dg5f.xml"/>
  <include file="../objects/egg.xml"/>
</mujoco>
