<!--
  cgp object: the flip box of the box-flip task (UR5e + DG-5F; the Panda + Allegro version
  reuses it). A light 5 x 5 x 11 cm box (think of a small carton), free to move.

  Frame: the body origin is the box centre; body z is the LONG axis (half-length 0.055 m),
  x and y the two short axes (half-width 0.025 m). Lying on a long face means body z
  horizontal; standing means body z vertical. Standing on a 5 x 5 cm end it tips over past
  atan(0.025 / 0.055) = 24.4 deg; lying, it rolls up about an end edge once tilted past
  atan(0.11 / 0.05) = 65.6 deg.

  Mass 0.08 kg (density 264 kg/m^3). Friction 1.0 sliding (MuJoCo takes the larger of the
  two geoms', and the table and the hand pads use 1.0 too): enough for the fingertips to drag
  the top face and for the bottom edge to pivot on the table without slipping. condim 4 adds
  torsional friction so a standing box does not spin on its end. solref 0.01 (stiffer than the
  0.02 default) keeps the edge from sinking into the table while it pivots.

  Visual-only geoms (contype/conaffinity 0, no mass): a darker band on one end, so the box's
  orientation (which end is up, which face it lies on) shows in the images.
-->
<mujoco model="flip_box">
  <worldbody>
    <body name="flip_box" pos="0.55 0 0.775">
      <freejoint name="flip_box_free"/>
      <geom name="flip_box_geom" type="box" size="0.025 0.025 0.055" mass="0.08"
            friction="1.0 0.005 0.0001" condim="4" solref="0.01 1" rgba="0.85 0.55 0.2 1"/>
      <geom name="flip_box_band" type="box" size="0.0252 0.0252 0.008" pos="0 0 0.04"
            contype="0" conaffinity="0" mass="0" rgba="0.25 0.3 0.6 1"/>
      <geom name="flip_box_stripe" type="box" size="0.0252 0.006 0.045" pos="0 0 -0.006"
            contype="0" conaffinity="0" mass="0" rgba="0.95 0.9 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
