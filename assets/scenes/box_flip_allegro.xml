<!--
  cgp scene of the box-flip-allegro task: Franka Panda + Allegro (Digit360 fingertips) in
  front of the table, with the same flip box as box-flip (assets/objects/flip_box.xml) lying
  on the table. The task places the box at reset (ahead of and to the left of the robot's
  centre line, under the Panda's home palm at (0.50, 0.20, 1.0)); the pose in the object file
  is only the compiled default.
-->
<mujoco model="box_flip_allegro">
  <include file="base.xml"/>
  <include file="../robots/panda_allegro.xml"/>
  <include file="../objects/flip_box.xml"/>
</mujoco>
