<!--
  cgp task scene `jar-open` (jar opening): Panda + Allegro (Digit360 fingertips) at the table
  with a jar fixed to the table and a threaded lid (assets/objects/jar.xml). The task places
  the jar at reset (position and yaw randomised) and screws the lid shut on it.
-->
<mujoco model="cgp_jar_open_scene">
  <include file="base.xml"/>
  <include file="../robots/panda_allegro.xml"/>
  <include file="../objects/jar.xml"/>
</mujoco>
