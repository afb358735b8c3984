<!--
  cgp robot model: Franka Emika Panda arm + Wonik Allegro V4 right hand (16 DoF) whose four
  stock fingertips are replaced by Meta Digit 360 tactile sensors.

  Hand-written, primitive-only MJCF (capsules / boxes / cylinders; no meshes), authored from the
  numbers in /work/shared/facts/panda.md, allegro.md and digit360.md (see
  assets/robots/README.md for sources, frames, naming contract and every approximation).

  Units: SI, angles in RADIANS (compiler angle="radian"; MuJoCo's compiler settings are global,
  so every file included next to this one is read in radians too).

  Frames:
    * arm: franka_description / Menagerie joint chain (panda.md section 2), every joint about
      local z; root body panda_link0 at world (0, 0, 0.75), on top of the pedestal of
      assets/scenes/base.xml. Flange at (0, 0, 0.107) in panda_link7.
    * mount: allegro_mount at the flange, rotated -45 deg about the flange z (the Franka-hand
      convention of mjx_panda.xml); it carries a 76 x 76 x 23 mm adapter plate.
    * hand: Allegro palm frame at (0, 0, 0.023 + 0.095) in the mount, i.e. (0, 0, 0.225) in
      panda_link7, same axes as the mount: fingers point +z, palm normal +x, index at +y,
      ring at -y, thumb root on +y below the knuckle line (allegro.md section 0).
    * Digit 360: sensor frame at (0, 0, 0.020) in each finger's distal link and (0, 0, 0.0353)
      in the thumb distal link, +z along the finger (digit360.md section 5).

  Actuators: one torque motor per joint (gear 1), arm joint1..joint7 then hand index j0..j3,
  middle j0..j3, ring j0..j3, thumb j0..j3.
  Home configuration (actuator order): custom numeric "panda_allegro_home".
-->
<mujoco model="panda_allegro">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <!-- ===================== Panda arm ===================== -->
    <default class="panda">
      <joint axis="0 0 1" limited="true" armature="0.1" damping="1"/>
      <geom type="capsule" material="panda_white" group="0"/>
      <motor gear="1" ctrllimited="true"/>
      <default class="panda_big">
        <motor ctrlrange="-87 87"/>
      </default>
      <default class="panda_small">
        <motor ctrlrange="-12 12"/>
      </default>
    </default>

    <!-- ===================== Allegro hand + Digit 360 ===================== -->
    <default class="allegro">
      <!-- armature ~ reflected rotor inertia behind the ~288:1 gearbox; no frictionloss -->
      <!-- stiff joint stops: solreflimit 4 ms (twice the 2 ms step, the stiffest MuJoCo allows) and a high limit impedance -->
      <joint limited="true" armature="0.0015" damping="0.01" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
      <geom type="box" condim="4" friction="1.0 0.005 0.0001" solref="0.01 1" material="allegro_black" group="0"/>
      <motor gear="1" ctrllimited="true" ctrlrange="-0.9 0.9"/>
      <site group="4" rgba="1 0.2 0.2 1" size="0.003"/>
      <!-- finger ab/adduction-like base joint (rotation about the finger's long axis) -->
      <default class="allegro_j0">
        <joint axis="0 0 1" range="-0.47 0.47"/>
      </default>
      <default class="allegro_flex">
        <joint axis="0 1 0"/>
      </default>
      <default class="digit360">
        <geom material="digit360_housing"/>
        <default class="digit360_gel">
          <!-- The elastomer is soft: a low, slowly rising contact impedance lets an object
               sink ~1 mm into the gel under ~1 N. The simulated Digit360 image does not use
               this penetration: its gel model indents by force (env/src/tactile/digit360). -->
          <geom type="capsule" size="0.012 0.0062" pos="0 0 0.0307" material="digit360_gel"
                solref="0.01 1" solimp="0.3 0.9 0.004"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="panda_white" rgba="0.93 0.93 0.93 1" specular="0.3" shininess="0.3"/>
    <material name="panda_dark" rgba="0.18 0.18 0.2 1"/>
    <material name="allegro_black" rgba="0.14 0.14 0.15 1" specular="0.3" shininess="0.3"/>
    <material name="allegro_adapter" rgba="0.55 0.56 0.6 1"/>
    <material name="digit360_housing" rgba="0.2 0.22 0.26 1"/>
    <material name="digit360_gel" rgba="0.85 0.86 0.88 1" specular="0.6" shininess="0.6"/>
  </asset>

  <worldbody>
    <body name="panda_link0" pos="0 0 0.75" childclass="panda">
      <!-- inertial set B (franka_description inertials.yaml), products of inertia dropped -->
      <inertial mass="2.3966" pos="-0.0172 0.0004 0.0745" diaginertia="0.0090 0.0115 0.0085"/>
      <!-- Franka self-collision capsules (franka_arm.xacro), radius / sphere-centre distance as published -->
      <geom name="panda_link0_col" size="0.06" fromto="-0.09 0 0.06 -0.06 0 0.06" material="panda_dark"/>

      <body name="panda_link1" pos="0 0 0.333">
        <inertial mass="2.7907" pos="0.00033 -0.02204 -0.04762" diaginertia="0.01565 0.01440 0.00500"/>
        <joint name="panda_joint1" range="-2.8973 2.8973"/>
        <!-- Franka: centre z -0.1915, length 0.283; lower sphere raised from z -0.333 to -0.27 so the
             capsule ends 3 mm above the robot mounting plane (it would otherwise cut into the pedestal) -->
        <geom name="panda_link1_col" size="0.06" fromto="0 0 -0.27 0 0 -0.05"/>

        <body name="panda_link2" pos="0 0 0" quat="1 -1 0 0">
          <inertial mass="2.5420" pos="0.00038 -0.09211 0.01908" diaginertia="0.01662 0.00463 0.01545"/>
          <joint name="panda_joint2" range="-1.7628 1.7628"/>
          <geom name="panda_link2_col" size="0.06" fromto="0 0 -0.06 0 0 0.06"/>

          <body name="panda_link3" pos="0 -0.316 0" quat="1 1 0 0">
            <inertial mass="2.2513" pos="0.05152 0.01696 -0.02971" diaginertia="0.00632 0.00866 0.00658"/>
            <joint name="panda_joint3" range="-2.8973 2.8973"/>
            <geom name="panda_link3_col" size="0.06" fromto="0 0 -0.22 0 0 -0.07"/>

            <body name="panda_link4" pos="0.0825 0 0" quat="1 1 0 0">
              <inertial mass="2.2037" pos="-0.05113 0.05825 0.01698" diaginertia="0.00785 0.00650 0.01003"/>
              <joint name="panda_joint4" range="-3.0718 -0.0698"/>
              <geom name="panda_link4_col" size="0.06" fromto="0 0 -0.06 0 0 0.06"/>

              <body name="panda_link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <inertial mass="2.2855" pos="-0.00005 0.03730 -0.09280" diaginertia="0.02297 0.02095 0.00431"/>
                <joint name="panda_joint5" range="-2.8973 2.8973"/>
                <geom name="panda_link5_col_a" size="0.06" fromto="0 0 -0.31 0 0 -0.21"/>
                <geom name="panda_link5_col_b" size="0.025" fromto="0 0.08 -0.20 0 0.08 -0.06"/>

                <body name="panda_link6" pos="0 0 0" quat="1 1 0 0">
                  <inertial mass="1.353" pos="0.06572 -0.00371 0.00153" diaginertia="0.00088 0.00278 0.00287"/>
                  <joint name="panda_joint6" range="-0.0175 3.7525"/>
                  <geom name="panda_link6_col" size="0.05" fromto="0 0 -0.07 0 0 0.01"/>

                  <body name="panda_link7" pos="0.088 0 0" quat="1 1 0 0">
                    <inertial mass="0.35973" pos="0.00089 -0.00044 0.05491" diaginertia="1.95e-4 1.92e-4 1.79e-4"/>
                    <joint name="panda_joint7" range="-2.8973 2.8973"/>
                    <geom name="panda_link7_col_a" size="0.04" fromto="0 0 -0.06 0 0 0.08" material="panda_dark"/>
                    <!-- flange connector bump, in the link7 frame rotated +pi/4 about z -->
                    <geom name="panda_link7_col_b" size="0.03" fromto="0.03889 0.03889 0.082 0.04596 0.04596 0.082" material="panda_dark"/>

                    <!-- ============ Allegro hand on the flange (-45 deg about z) ============ -->
                    <body name="allegro_mount" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834" childclass="allegro">
                      <!-- ASSUMPTION: adapter plate mass 0.1 kg (size from Meta's allegro_mount, 76 x 76 x 23 mm) -->
                      <inertial mass="0.1" pos="0 0 0.0115" diaginertia="5.25e-05 5.25e-05 9.63e-05"/>
                      <geom name="allegro_adapter_col" size="0.038 0.038 0.0115" pos="0 0 0.0115" material="allegro_adapter"/>
                      <!-- wrist camera: on the palmar (+x) side of the adapter, looking 12 deg off the
                           finger axis toward the palm normal -->
                      <camera name="wristview" pos="0.05 0 0.0115" xyaxes="0 -1 0 -0.978 0 0.208" fovy="80"/>

                      <body name="allegro_palm" pos="0 0 0.118">
                        <!-- V4 palm mass; CoM at the palm-block centre (the xacro writes +0.0475, but the
                             palm spans z -0.095..0); inertia of a uniform 40.8 x 113 x 95 mm block -->
                        <inertial mass="0.4154" pos="-0.0093 0 -0.0475" diaginertia="7.54e-04 3.70e-04 5.0e-04"/>
                        <!-- end-effector frame tracked by the arm controller: palm origin, palm axes
                             (x = palm normal, z = finger direction) -->
                        <site name="ee" pos="0 0 0" size="0.006"/>
                        <!-- palm as three blocks (Digit360 Allegro URDF split); palmar face at x = 0.0117 -->
                        <geom name="allegro_palm_col_a" size="0.0207 0.056 0.0224" pos="-0.009 0 -0.023"/>
                        <geom name="allegro_palm_col_b" size="0.0207 0.0269 0.0214" pos="-0.009 -0.0253 -0.0667"/>
                        <geom name="allegro_palm_col_c" size="0.0207 0.036 0.0065" pos="-0.0093 -0.0056 -0.0887"/>

                        <!-- ================= index (rolled -5 deg about x) ================= -->
                        <body name="allegro_index_link0" pos="0 0.0435 -0.001542" quat="0.999048 -0.0436194 0 0">
                          <inertial mass="0.0119" pos="0 0 0.0082" diaginertia="1.02e-06 6.48e-07 1.13e-06"/>
                          <joint name="allegro_index_j0" class="allegro_j0"/>
                          <geom name="allegro_index_link0_col" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                          <body name="allegro_index_link1" pos="0 0 0.0164">
                            <inertial mass="0.065" pos="0 0 0.027" diaginertia="1.99e-05 1.79e-05 6.18e-06"/>
                            <joint name="allegro_index_j1" class="allegro_flex" range="-0.196 1.61"/>
                            <geom name="allegro_index_link1_col" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                            <body name="allegro_index_link2" pos="0 0 0.054">
                              <inertial mass="0.0355" pos="0 0 0.0192" diaginertia="6.6e-06 5.5e-06 3.37e-06"/>
                              <joint name="allegro_index_j2" class="allegro_flex" range="-0.174 1.709"/>
                              <geom name="allegro_index_link2_col" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                              <body name="allegro_index_link3" pos="0 0 0.0384">
                                <inertial mass="0.0096" pos="0 0 0.008" diaginertia="6.22e-07 4.87e-07 7.49e-07"/>
                                <joint name="allegro_index_j3" class="allegro_flex" range="-0.227 1.618"/>
                                <!-- distal block shortened where the stock tip was removed (Digit360 URDF) -->
                                <geom name="allegro_index_link3_col" size="0.0098 0.01175 0.007" pos="0 0 0.008"/>
                                <body name="digit360_index" pos="0 0 0.020" childclass="digit360">
                                  <!-- ASSUMPTION: Digit 360 mass 0.03 kg (undocumented) -->
                                  <inertial mass="0.03" pos="0.0004 0 0.0157" diaginertia="8.98e-06 9.65e-06 4.58e-06"/>
                                  <geom name="digit360_index_housing" size="0.0162 0.014 0.012" pos="0.0006 0 0.008"/>
                                  <geom name="digit360_index_neck" type="cylinder" size="0.0125 0.00275" pos="0 0 0.02175"/>
                                  <geom name="digit360_index_gel" class="digit360_gel"/>
                                  <site name="digit360_index_lens" pos="0 0 0.0245"/>
                                  <site name="tip_index" pos="0 0 0.0369"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ================= middle ================= -->
                        <body name="allegro_middle_link0" pos="0 0 0.0007">
                          <inertial mass="0.0119" pos="0 0 0.0082" diaginertia="1.02e-06 6.48e-07 1.13e-06"/>
                          <joint name="allegro_middle_j0" class="allegro_j0"/>
                          <geom name="allegro_middle_link0_col" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                          <body name="allegro_middle_link1" pos="0 0 0.0164">
                            <inertial mass="0.065" pos="0 0 0.027" diaginertia="1.99e-05 1.79e-05 6.18e-06"/>
                            <joint name="allegro_middle_j1" class="allegro_flex" range="-0.196 1.61"/>
                            <geom name="allegro_middle_link1_col" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                            <body name="allegro_middle_link2" pos="0 0 0.054">
                              <inertial mass="0.0355" pos="0 0 0.0192" diaginertia="6.6e-06 5.5e-06 3.37e-06"/>
                              <joint name="allegro_middle_j2" class="allegro_flex" range="-0.174 1.709"/>
                              <geom name="allegro_middle_link2_col" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                              <body name="allegro_middle_link3" pos="0 0 0.0384">
                                <inertial mass="0.0096" pos="0 0 0.008" diaginertia="6.22e-07 4.87e-07 7.49e-07"/>
                                <joint name="allegro_middle_j3" class="allegro_flex" range="-0.227 1.618"/>
                                <geom name="allegro_middle_link3_col" size="0.0098 0.01175 0.007" pos="0 0 0.008"/>
                                <body name="digit360_middle" pos="0 0 0.020" childclass="digit360">
                                  <!-- ASSUMPTION: Digit 360 mass 0.03 kg (undocumented) -->
                                  <inertial mass="0.03" pos="0.0004 0 0.0157" diaginertia="8.98e-06 9.65e-06 4.58e-06"/>
                                  <geom name="digit360_middle_housing" size="0.0162 0.014 0.012" pos="0.0006 0 0.008"/>
                                  <geom name="digit360_middle_neck" type="cylinder" size="0.0125 0.00275" pos="0 0 0.02175"/>
                                  <geom name="digit360_middle_gel" class="digit360_gel"/>
                                  <site name="digit360_middle_lens" pos="0 0 0.0245"/>
                                  <site name="tip_middle" pos="0 0 0.0369"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ================= ring (rolled +5 deg about x) ================= -->
                        <body name="allegro_ring_link0" pos="0 -0.0435 -0.001542" quat="0.999048 0.0436194 0 0">
                          <inertial mass="0.0119" pos="0 0 0.0082" diaginertia="1.02e-06 6.48e-07 1.13e-06"/>
                          <joint name="allegro_ring_j0" class="allegro_j0"/>
                          <geom name="allegro_ring_link0_col" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                          <body name="allegro_ring_link1" pos="0 0 0.0164">
                            <inertial mass="0.065" pos="0 0 0.027" diaginertia="1.99e-05 1.79e-05 6.18e-06"/>
                            <joint name="allegro_ring_j1" class="allegro_flex" range="-0.196 1.61"/>
                            <geom name="allegro_ring_link1_col" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                            <body name="allegro_ring_link2" pos="0 0 0.054">
                              <inertial mass="0.0355" pos="0 0 0.0192" diaginertia="6.6e-06 5.5e-06 3.37e-06"/>
                              <joint name="allegro_ring_j2" class="allegro_flex" range="-0.174 1.709"/>
                              <geom name="allegro_ring_link2_col" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                              <body name="allegro_ring_link3" pos="0 0 0.0384">
                                <inertial mass="0.0096" pos="0 0 0.008" diaginertia="6.22e-07 4.87e-07 7.49e-07"/>
                                <joint name="allegro_ring_j3" class="allegro_flex" range="-0.227 1.618"/>
                                <geom name="allegro_ring_link3_col" size="0.0098 0.01175 0.007" pos="0 0 0.008"/>
                                <body name="digit360_ring" pos="0 0 0.020" childclass="digit360">
                                  <!-- ASSUMPTION: Digit 360 mass 0.03 kg (undocumented) -->
                                  <inertial mass="0.03" pos="0.0004 0 0.0157" diaginertia="8.98e-06 9.65e-06 4.58e-06"/>
                                  <geom name="digit360_ring_housing" size="0.0162 0.014 0.012" pos="0.0006 0 0.008"/>
                                  <geom name="digit360_ring_neck" type="cylinder" size="0.0125 0.00275" pos="0 0 0.02175"/>
                                  <geom name="digit360_ring_gel" class="digit360_gel"/>
                                  <site name="digit360_ring_lens" pos="0 0 0.0245"/>
                                  <site name="tip_ring" pos="0 0 0.0369"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ================= thumb: rpy (0, -95 deg, -90 deg); j0 about -x ================= -->
                        <body name="allegro_thumb_link0" pos="-0.0182 0.019333 -0.045987" quat="0.477714 -0.521334 -0.521334 -0.477714">
                          <inertial mass="0.0176" pos="-0.0179 0.009 0.0145" diaginertia="4.73e-06 4.92e-06 3.58e-06"/>
                          <joint name="allegro_thumb_j0" axis="-1 0 0" range="0.263 1.396"/>
                          <geom name="allegro_thumb_link0_col" size="0.0179 0.017 0.02275" pos="-0.0179 0.009 0.0145"/>
                          <body name="allegro_thumb_link1" pos="-0.027 0.005 0.0399">
                            <inertial mass="0.0119" pos="0 0 0.00885" diaginertia="1.06e-06 6.92e-07 1.13e-06"/>
                            <joint name="allegro_thumb_j1" axis="0 0 1" range="-0.105 1.163"/>
                            <geom name="allegro_thumb_link1_col" size="0.0098 0.01375 0.00885" pos="0 0 0.00885"/>
                            <body name="allegro_thumb_link2" pos="0 0 0.0177">
                              <inertial mass="0.038" pos="0 0 0.0257" diaginertia="1.08e-05 9.58e-06 3.61e-06"/>
                              <joint name="allegro_thumb_j2" class="allegro_flex" range="-0.189 1.644"/>
                              <geom name="allegro_thumb_link2_col" size="0.0098 0.01375 0.0257" pos="0 0 0.0257"/>
                              <body name="allegro_thumb_link3" pos="0 0 0.0514">
                                <inertial mass="0.0388" pos="0 0 0.01615" diaginertia="5.82e-06 4.49e-06 3.56e-06"/>
                                <joint name="allegro_thumb_j3" class="allegro_flex" range="-0.162 1.719"/>
                                <geom name="allegro_thumb_link3_col" size="0.0093 0.01375 0.01615" pos="0 0 0.01615"/>
                                <body name="digit360_thumb" pos="0 0 0.0353" childclass="digit360">
                                  <!-- ASSUMPTION: Digit 360 mass 0.03 kg (undocumented) -->
                                  <inertial mass="0.03" pos="0.0004 0 0.0157" diaginertia="8.98e-06 9.65e-06 4.58e-06"/>
                                  <geom name="digit360_thumb_housing" size="0.0162 0.014 0.012" pos="0.0006 0 0.008"/>
                                  <geom name="digit360_thumb_neck" type="cylinder" size="0.0125 0.00275" pos="0 0 0.02175"/>
                                  <geom name="digit360_thumb_gel" class="digit360_gel"/>
                                  <site name="digit360_thumb_lens" pos="0 0 0.0245"/>
                                  <site name="tip_thumb" pos="0 0 0.0369"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- arm: link0 is welded to the world, so MuJoCo's parent-child filter does not cover it -->
    <exclude body1="panda_link0" body2="panda_link1"/>
    <!-- Franka's link3 capsule (z -0.22..-0.07) also stands in for the link2 upper-arm tube next to the
         shoulder, so with joint2 near +-pi/2 it touches the link1 capsule; the real link2 tube is
         adjacent to link1 and the link3 (elbow) part cannot reach link1 within the joint limits -->
    <exclude body1="panda_link1" body2="panda_link3"/>
    <!-- hand mount against the flange link (welded, listed for clarity) -->
    <exclude body1="panda_link7" body2="allegro_mount"/>
    <!-- Allegro finger bases and thumb base/proximal overlap the palm blocks (as in Menagerie) -->
    <exclude body1="allegro_palm" body2="allegro_index_link0"/>
    <exclude body1="allegro_palm" body2="allegro_middle_link0"/>
    <exclude body1="allegro_palm" body2="allegro_ring_link0"/>
    <exclude body1="allegro_palm" body2="allegro_thumb_link0"/>
    <exclude body1="allegro_palm" body2="allegro_thumb_link1"/>
  </contact>

  <actuator>
    <!-- arm, joint1 -> joint7 -->
    <motor name="panda_joint1_motor" joint="panda_joint1" class="panda_big"/>
    <motor name="panda_joint2_motor" joint="panda_joint2" class="panda_big"/>
    <motor name="panda_joint3_motor" joint="panda_joint3" class="panda_big"/>
    <motor name="panda_joint4_motor" joint="panda_joint4" class="panda_big"/>
    <motor name="panda_joint5_motor" joint="panda_joint5" class="panda_small"/>
    <motor name="panda_joint6_motor" joint="panda_joint6" class="panda_small"/>
    <motor name="panda_joint7_motor" joint="panda_joint7" class="panda_small"/>
    <!-- hand: index, middle, ring, thumb; j0..j3 each; 0.9 N m -->
    <motor name="allegro_index_j0_motor" joint="allegro_index_j0" class="allegro"/>
    <motor name="allegro_index_j1_motor" joint="allegro_index_j1" class="allegro"/>
    <motor name="allegro_index_j2_motor" joint="allegro_index_j2" class="allegro"/>
    <motor name="allegro_index_j3_motor" joint="allegro_index_j3" class="allegro"/>
    <motor name="allegro_middle_j0_motor" joint="allegro_middle_j0" class="allegro"/>
    <motor name="allegro_middle_j1_motor" joint="allegro_middle_j1" class="allegro"/>
    <motor name="allegro_middle_j2_motor" joint="allegro_middle_j2" class="allegro"/>
    <motor name="allegro_middle_j3_motor" joint="allegro_middle_j3" class="allegro"/>
    <motor name="allegro_ring_j0_motor" joint="allegro_ring_j0" class="allegro"/>
    <motor name="allegro_ring_j1_motor" joint="allegro_ring_j1" class="allegro"/>
    <motor name="allegro_ring_j2_motor" joint="allegro_ring_j2" class="allegro"/>
    <motor name="allegro_ring_j3_motor" joint="allegro_ring_j3" class="allegro"/>
    <motor name="allegro_thumb_j0_motor" joint="allegro_thumb_j0" class="allegro"/>
    <motor name="allegro_thumb_j1_motor" joint="allegro_thumb_j1" class="allegro"/>
    <motor name="allegro_thumb_j2_motor" joint="allegro_thumb_j2" class="allegro"/>
    <motor name="allegro_thumb_j3_motor" joint="allegro_thumb_j3" class="allegro"/>
  </actuator>

  <custom>
    <!-- Home configuration in ACTUATOR order (7 arm + 16 hand), found by damped-least-squares IK on
         site "ee": palm origin at world (0.50, 0.20, 1.00) (0.25 m above the table top, 0.20 m to
         the robot's left of the table centre line), palm normal (ee x) = -world z, fingers
         (ee z) = +world x.
         Why not (0.45, 0, 1.00): with the 0.225 m hand stack pointing forward horizontally the
         Panda is cramped near its base on the centre line. There the best IK solution is only
         ~0.12 rad from the joint4/joint5 limits, no solution exists above z ~ 1.03, and a 5 cm /
         20 deg step target is out of reach. At (0.50, 0.20, 1.00) every arm joint is >= 0.49 rad
         from its limits (joint5 0.49, joint4 0.50), and 5 cm moves along +-x/y/z keep >= 0.36 rad.
         Hand: mildly flexed, every joint >= 0.35 rad from both limits (finger j0 at 0 = centre of
         +-0.47). Home, and home with +0.3 rad on every hand joint, are contact-free. -->
    <numeric name="panda_allegro_home" size="23"
             data="-1.0014 -0.9122 1.6614 -2.5686 -2.4075 2.4928 1.1998
                   0.00 0.20 0.25 0.20
                   0.00 0.20 0.25 0.20
                   0.00 0.20 0.25 0.20
                   0.65 0.40 0.30 0.30"/>
  </custom>
</mujoco>
