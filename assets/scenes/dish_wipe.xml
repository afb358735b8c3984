<!--
  cgp scene `dish-wipe`: UR5e + DG-5F, an oval plate with dirt (assets/objects/dish.xml) and a
  soft sponge (a trilinear flexcomp) beside it on the table. The task moves the table (height),
  the dish and the sponge at reset; the poses here are the nominal ones.
-->
<mujoco model="dish_wipe">
  <include file="base.xml"/>
  <include file="../robots/ur5e_dg5f.xml"/>
  <include file="../objects/dish.xml"/>
  <!-- flex elasticity needs the discrete (implicit-in-passive-forces) integrator in MuJoCo 3.17 -->
  <option integrator="discrete"/>

  <worldbody>
    <!-- sponge: 3 x 4 x 2 vertices -> 5 x 8 x 3 cm (vertex spheres r 5 mm included), 20 g;
         trilinear: 8 nodes (24 slide dofs), foam-like linear elasticity -->
    <flexcomp name="sponge" type="grid" dim="3" dof="trilinear" count="3 4 2"
              spacing="0.02 0.0233 0.02" pos="0.55 -0.15 0.765" radius="0.005" mass="0.02"
              rgba="0.95 0.8 0.2 1">
      <elasticity young="2e4" poisson="0.2" damping="0.002"/>
      <contact condim="3" friction="1.5 0.005 0.0001" solref="0.01 1" selfcollide="none"/>
    </flexcomp>
  </worldbody>
</mujoco>
