<!--
  cgp scene of the box-flip task: UR5e + DG-5F in front of the table, with the flip box
  (assets/objects/flip_box.xml) lying on the table. The task places the box at reset; the
  pose below is only the compiled default.
-->
<mujoco model="box_flip">
  <include file="base.xml"/>
  <include file="../robots/ur5e_dg5f.xml"/>
  <include file="../objects/flip_box.xml"/>
</mujoco>
