<!--
  cgp robot model: Universal Robots UR5e arm + Tesollo DG-5F right hand (20 DoF).

  Hand-written, primitive-only MJCF (capsules / boxes / cylinders; no meshes), authored from the
  numbers in /work/shared/facts/ur5e.md and dg5f.md (see assets/robots/README.md for sources,
  frames, naming contract and every approximation).

  Units: SI, angles in RADIANS (compiler angle="radian"; MuJoCo's compiler settings are global,
  so every file included next to this one is read in radians too).

  Frames:
    * arm: Menagerie-style UR5e body chain (ur5e.md section 2); root body at world (0, 0, 0.75),
      i.e. on top of the pedestal of assets/scenes/base.xml.
    * hand: DG-5F frames are all parallel at q = 0; fingers point +z, palm normal is +x,
      thumb/index on +y, ring/little on -y (dg5f.md section 1).
    * mount: rl_dg_mount at (0, 0.1, 0) in wrist_3 (the tool flange), mount z = wrist_3 +y
      (flange normal), mount x = wrist_3 -z, mount y = wrist_3 -x.

  Actuators: one torque motor per joint (gear 1), arm base->flange then hand f1j1..f5j4.
  Home configuration (actuator order): custom numeric "ur5e_dg5f_home".
-->
<mujoco model="ur5e_dg5f">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <!-- ===================== UR5e arm ===================== -->
    <default class="ur5e">
      <joint axis="0 1 0" limited="true" range="-6.283185 6.283185" armature="0.1" damping="5"/>
      <geom type="capsule" material="ur5e_grey" group="0"/>
      <motor gear="1" ctrllimited="true"/>
      <!-- "size3" joints (shoulder_pan, shoulder_lift, elbow): 150 N m -->
      <default class="ur5e_size3">
        <joint damping="5"/>
        <motor ctrlrange="-150 150"/>
      </default>
      <!-- "size1" joints (wrists): 28 N m -->
      <default class="ur5e_size1">
        <joint damping="2"/>
        <motor ctrlrange="-28 28"/>
      </default>
    </default>

    <!-- ===================== DG-5F hand ===================== -->
    <default class="dg5f">
      <!-- armature ~ reflected rotor inertia behind a high-ratio gearbox; no frictionloss -->
      <!-- stiff joint stops: solreflimit 4 ms (twice the 2 ms step, the stiffest MuJoCo allows) and a high limit impedance -->
      <joint limited="true" armature="0.0015" damping="0.01" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>
      <geom condim="4" friction="1.0 0.005 0.0001" solref="0.01 1" material="dg5f_dark" group="0"/>
      <motor gear="1" ctrllimited="true" ctrlrange="-1.5 1.5"/>
      <site group="4" rgba="1 0.2 0.2 1" size="0.003"/>
      <default class="dg5f_tip">
        <geom type="capsule" size="0.0095" material="dg5f_pad"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="ur5e_grey" rgba="0.72 0.74 0.77 1" specular="0.3" shininess="0.3"/>
    <material name="ur5e_blue" rgba="0.22 0.36 0.55 1" specular="0.3" shininess="0.3"/>
    <material name="ur5e_black" rgba="0.12 0.12 0.13 1"/>
    <material name="dg5f_dark" rgba="0.25 0.26 0.28 1" specular="0.4" shininess="0.4"/>
    <material name="dg5f_silver" rgba="0.62 0.63 0.66 1" specular="0.5" shininess="0.5"/>
    <material name="dg5f_pad" rgba="0.08 0.08 0.09 1"/>
  </asset>

  <worldbody>
    <!-- Base: Menagerie rotates the UR5e base +90 deg about z (quat 1 0 0 1). -->
    <body name="ur5e_base" pos="0 0 0.75" quat="1 0 0 1" childclass="ur5e">
      <inertial mass="4.0" pos="0 0 0" diaginertia="0.004433 0.004433 0.0072"/>
      <geom name="ur5e_base_col" type="cylinder" size="0.075 0.045" pos="0 0 0.045" material="ur5e_black"/>

      <body name="shoulder_link" pos="0 0 0.163">
        <inertial mass="3.7" pos="0 0 0" diaginertia="0.010268 0.010268 0.00666"/>
        <joint name="shoulder_pan" class="ur5e_size3" axis="0 0 1"/>
        <geom name="ur5e_shoulder_col" size="0.06 0.06" pos="0 0 -0.04" material="ur5e_blue"/>

        <!-- +90 deg about y -->
        <body name="upper_arm_link" pos="0 0.138 0" quat="1 0 1 0">
          <inertial mass="8.393" pos="0 0 0.2125" diaginertia="0.133886 0.133886 0.0151074"/>
          <joint name="shoulder_lift" class="ur5e_size3"/>
          <!-- shoulder joint housing (along y) and upper-arm tube (along z) -->
          <geom name="ur5e_upper_arm_col_a" size="0.06 0.06" pos="0 -0.04 0" quat="1 1 0 0" material="ur5e_blue"/>
          <geom name="ur5e_upper_arm_col_b" size="0.05 0.2" pos="0 0 0.2"/>

          <body name="forearm_link" pos="0 -0.131 0.425">
            <inertial mass="2.275" pos="0 0 0.196" diaginertia="0.0311796 0.0311796 0.004095"/>
            <!-- the only UR5e joint limited to +-pi -->
            <joint name="elbow" class="ur5e_size3" range="-3.141593 3.141593"/>
            <geom name="ur5e_forearm_col_a" size="0.055 0.06" pos="0 0.08 0" quat="1 1 0 0" material="ur5e_blue"/>
            <geom name="ur5e_forearm_col_b" size="0.038 0.19" pos="0 0 0.2"/>

            <!-- +90 deg about y -->
            <body name="wrist_1_link" pos="0 0 0.392" quat="1 0 1 0">
              <inertial mass="1.219" pos="0 0.127 0" diaginertia="0.0025599 0.0025599 0.0021942"/>
              <joint name="wrist_1" class="ur5e_size1"/>
              <geom name="ur5e_wrist_1_col" size="0.04 0.07" pos="0 0.05 0" quat="1 1 0 0" material="ur5e_blue"/>

              <body name="wrist_2_link" pos="0 0.127 0">
                <inertial mass="1.219" pos="0 0 0.1" diaginertia="0.0025599 0.0025599 0.0021942"/>
                <joint name="wrist_2" class="ur5e_size1" axis="0 0 1"/>
                <geom name="ur5e_wrist_2_col_a" size="0.04 0.06" pos="0 0 0.04"/>
                <geom name="ur5e_wrist_2_col_b" size="0.04 0.04" pos="0 0.02 0.1" quat="1 1 0 0" material="ur5e_blue"/>

                <body name="wrist_3_link" pos="0 0 0.1">
                  <!-- principal axes rotated 90 deg about z (Menagerie) -->
                  <inertial mass="0.1889" pos="0 0.0771683 0" quat="1 0 0 1" diaginertia="0.000132134 9.90863e-05 9.90863e-05"/>
                  <joint name="wrist_3" class="ur5e_size1"/>
                  <!-- flange cylinder, top face at y = 0.10 (the tool flange) -->
                  <geom name="ur5e_flange_col" type="cylinder" size="0.04 0.02" pos="0 0.08 0" quat="1 1 0 0" material="ur5e_black"/>

                  <!-- ================= Tesollo DG-5F right hand ================= -->
                  <!-- Mount on the flange: mount z = wrist_3 +y (flange normal). -->
                  <body name="rl_dg_mount" pos="0 0.1 0" xyaxes="0 0 -1 -1 0 0" childclass="dg5f">
                    <inertial mass="0.05" pos="0 0 0.005" diaginertia="1.1e-05 1.1e-05 2.05e-05"/>
                    <geom name="rl_dg_mount_col" type="cylinder" size="0.031 0.006" pos="0 0 0.006" material="dg5f_silver"/>

                    <!-- wrist housing -->
                    <body name="rl_dg_base" pos="0 0 0.004">
                      <inertial mass="0.51" pos="-0.0006 0.0005 0.0374" diaginertia="4.86e-04 4.91e-04 4.34e-04"/>
                      <!-- mesh bbox is r 0.035, z 0..0.092; cut at the palm bottom (z 0.0698), where the palm box takes over -->
                      <geom name="rl_dg_base_col" type="cylinder" size="0.035 0.0349" pos="0 0 0.0349"/>
                      <!-- wrist camera: below the palmar face of the wrist housing, looking
                           12 deg off the finger axis toward the palm normal (+x). -->
                      <camera name="wristview" pos="0.052 0 0.02" xyaxes="0 -1 0 -0.978 0 0.208" fovy="80"/>

                      <body name="rl_dg_palm" pos="0 0 0.0698">
                        <!-- products of inertia (Ixz -2.2e-5, Iyz -4.9e-5) dropped -->
                        <inertial mass="0.4007" pos="-0.0090 0.0010 0.0413" diaginertia="5.27e-04 4.17e-04 4.58e-04"/>
                        <!-- end-effector frame tracked by the arm controller: palm origin, palm axes
                             (x = palm normal, z = finger direction) -->
                        <site name="ee" pos="0 0 0" size="0.006"/>
                        <!-- a: palm block below the knuckles; palmar (+x) face at x = 0.014 (the mesh bbox
                               reaches 0.0275, but the thumb root sits at x 0.026 in a recess of the real palm);
                               this +x face is the palm's inner (tactile) surface
                             b: dorsal plate behind the finger knuckles -->
                        <geom name="rl_dg_palm_col_a" type="box" size="0.0253 0.04045 0.0275" pos="-0.0113 0.00245 0.0275"/>
                        <geom name="rl_dg_palm_col_b" type="box" size="0.0065 0.04045 0.02205" pos="-0.0301 0.00245 0.07705"/>

                        <!-- ======== finger 1: thumb (links along +y at q = 0; inner side is +z) ======== -->
                        <body name="rl_dg_1_1" pos="-0.0162 0.019 0.0128">
                          <inertial mass="0.0482" pos="0.0215 0 0.0028" diaginertia="4.8e-06 1.9e-05 1.7e-05"/>
                          <joint name="rj_dg_1_1" axis="1 0 0" range="-0.38397 1.34390"/>
                          <geom name="rl_dg_1_1_col" type="box" size="0.0313 0.0095 0.01435" pos="0.0201 0 0.00315"/>
                          <body name="rl_dg_1_2" pos="0.04195 0 0">
                            <inertial mass="0.0164" pos="0.0006 0.0155 0.0006" diaginertia="3.3e-06 1.4e-06 3.3e-06"/>
                            <joint name="rj_dg_1_2" axis="0 0 1" range="-2.70526 0"/>
                            <geom name="rl_dg_1_2_col" type="capsule" size="0.011" fromto="0 0.0045 0 0 0.0265 0"/>
                            <body name="rl_dg_1_3" pos="0 0.031 0">
                              <inertial mass="0.0362" pos="0 0.0148 0" diaginertia="1.0e-05 2.6e-06 1.06e-05"/>
                              <joint name="rj_dg_1_3" axis="1 0 0" range="-1.570796 1.570796"/>
                              <geom name="rl_dg_1_3_col" type="capsule" size="0.010" fromto="0 0.0005 0 0 0.0353 0"/>
                              <body name="rl_dg_1_4" pos="0 0.0388 0">
                                <!-- distal + fixed tip (0.0505 + 0.005 kg) merged -->
                                <inertial mass="0.0555" pos="-0.00018 0.0210 -0.00002" diaginertia="1.94e-05 4.0e-06 2.0e-05"/>
                                <joint name="rj_dg_1_4" axis="1 0 0" range="-1.570796 1.570796"/>
                                <geom name="rl_dg_1_4_col" type="capsule" size="0.0095" fromto="0 0.0005 0 0 0.028 0"/>
                                <!-- fingertip: tip link at y 0.0363, pad 16.1 mm long, on the +z side -->
                                <geom name="rl_dg_1_tip_col" class="dg5f_tip" fromto="0 0.038 0 0 0.0429 0"/>
                                <site name="tip_thumb" pos="0 0.0443 0.0094"/>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ======== finger 2: index ======== -->
                        <body name="rl_dg_2_1" pos="-0.0071 0.027 0.0661">
                          <inertial mass="0.0546" pos="0.0011 0.0002 0.0235" diaginertia="1.29e-05 1.82e-05 1.12e-05"/>
                          <joint name="rj_dg_2_1" axis="1 0 0" range="-0.54105 0.34907"/>
                          <!-- knuckle (ab/adduction) housing; narrowed to +-10.5 mm in y and cut at z 0.030 -->
                          <geom name="rl_dg_2_1_col" type="box" size="0.02135 0.0105 0.01825" pos="0.00575 0 0.01175"/>
                          <body name="rl_dg_2_2" pos="0.01765 0 0.0265">
                            <inertial mass="0.0362" pos="0 0 0.0240" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                            <joint name="rj_dg_2_2" axis="0 1 0" range="0 2.00713"/>
                            <geom name="rl_dg_2_2_col" type="capsule" size="0.010" fromto="0 0 0.0035 0 0 0.0383"/>
                            <body name="rl_dg_2_3" pos="0 0 0.0388">
                              <inertial mass="0.0362" pos="0 0 0.0240" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                              <joint name="rj_dg_2_3" axis="0 1 0" range="-1.570796 1.570796"/>
                              <geom name="rl_dg_2_3_col" type="capsule" size="0.010" fromto="0 0 0.0035 0 0 0.0383"/>
                              <body name="rl_dg_2_4" pos="0 0 0.0388">
                                <inertial mass="0.0316" pos="0 0.00034 0.0202" diaginertia="7.4e-06 7.0e-06 2.3e-06"/>
                                <joint name="rj_dg_2_4" axis="0 1 0" range="-1.570796 1.570796"/>
                                <geom name="rl_dg_2_4_col" type="capsule" size="0.0095" fromto="0 0 0.0035 0 0 0.019"/>
                                <!-- fingertip: tip link at z 0.0255, pad 16.1 mm long on the +x (palmar) side -->
                                <geom name="rl_dg_2_tip_col" class="dg5f_tip" fromto="0 0 0.027 0 0 0.0321"/>
                                <site name="tip_index" pos="0.0094 0 0.0335"/>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ======== finger 3: middle ======== -->
                        <body name="rl_dg_3_1" pos="-0.0071 0.0025 0.0701">
                          <inertial mass="0.0526" pos="0.0013 -0.0002 0.0234" diaginertia="1.18e-05 1.76e-05 1.02e-05"/>
                          <joint name="rj_dg_3_1" axis="1 0 0" range="-0.43633 0.43633"/>
                          <geom name="rl_dg_3_1_col" type="box" size="0.02135 0.0105 0.01825" pos="0.00575 0 0.01175"/>
                          <body name="rl_dg_3_2" pos="0.01765 0 0.0265">
                            <inertial mass="0.0362" pos="0 0 0.0240" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                            <joint name="rj_dg_3_2" axis="0 1 0" range="0 2.00713"/>
                            <geom name="rl_dg_3_2_col" type="capsule" size="0.010" fromto="0 0 0.0035 0 0 0.0383"/>
                            <body name="rl_dg_3_3" pos="0 0 0.0388">
                              <inertial mass="0.0362" pos="0 0 0.0240" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                              <joint name="rj_dg_3_3" axis="0 1 0" range="-1.570796 1.570796"/>
                              <geom name="rl_dg_3_3_col" type="capsule" size="0.010" fromto="0 0 0.0035 0 0 0.0383"/>
                              <body name="rl_dg_3_4" pos="0 0 0.0388">
                                <inertial mass="0.0316" pos="0 0.00034 0.0202" diaginertia="7.4e-06 7.0e-06 2.3e-06"/>
                                <joint name="rj_dg_3_4" axis="0 1 0" range="-1.570796 1.570796"/>
                                <geom name="rl_dg_3_4_col" type="capsule" size="0.0095" fromto="0 0 0.0035 0 0 0.019"/>
                                <geom name="rl_dg_3_tip_col" class="dg5f_tip" fromto="0 0 0.027 0 0 0.0321"/>
                                <site name="tip_middle" pos="0.0094 0 0.0335"/>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ======== finger 4: ring ======== -->
                        <body name="rl_dg_4_1" pos="-0.0071 -0.022 0.0621">
                          <inertial mass="0.0548" pos="0.0001 -0.0006 0.0235" diaginertia="1.29e-05 1.83e-05 1.13e-05"/>
                          <joint name="rj_dg_4_1" axis="1 0 0" range="-0.26180 0.55851"/>
                          <geom name="rl_dg_4_1_col" type="box" size="0.02135 0.0105 0.01825" pos="0.00575 0 0.01175"/>
                          <body name="rl_dg_4_2" pos="0.01765 0 0.0265">
                            <inertial mass="0.0362" pos="0 0 0.0240" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                            <joint name="rj_dg_4_2" axis="0 1 0" range="0 1.91986"/>
                            <geom name="rl_dg_4_2_col" type="capsule" size="0.010" fromto="0 0 0.0035 0 0 0.0383"/>
                            <body name="rl_dg_4_3" pos="0 0 0.0388">
                              <inertial mass="0.0362" pos="0 0 0.0240" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                              <joint name="rj_dg_4_3" axis="0 1 0" range="-1.570796 1.570796"/>
                              <geom name="rl_dg_4_3_col" type="capsule" size="0.010" fromto="0 0 0.0035 0 0 0.0383"/>
                              <body name="rl_dg_4_4" pos="0 0 0.0388">
                                <inertial mass="0.0316" pos="0 0.00034 0.0202" diaginertia="7.4e-06 7.0e-06 2.3e-06"/>
                                <joint name="rj_dg_4_4" axis="0 1 0" range="-1.570796 1.570796"/>
                                <geom name="rl_dg_4_4_col" type="capsule" size="0.0095" fromto="0 0 0.0035 0 0 0.019"/>
                                <geom name="rl_dg_4_tip_col" class="dg5f_tip" fromto="0 0 0.027 0 0 0.0321"/>
                                <site name="tip_ring" pos="0.0094 0 0.0335"/>
                              </body>
                            </body>
                          </body>
                        </body>

                        <!-- ======== finger 5: little (5_1 = palm-fold / CMC link) ======== -->
                        <body name="rl_dg_5_1" pos="0.0103 -0.0195 0.0182">
                          <inertial mass="0.0744" pos="-0.0043 -0.0250 0.0140" diaginertia="3.58e-05 2.97e-05 2.07e-05"/>
                          <joint name="rj_dg_5_1" axis="0 0 1" range="0 1.04720"/>
                          <!-- metacarpal block (mesh bbox x -0.0232..0.0112, y -0.040..0.0065); top cut from z 0.0476
                               to 0.0335 so it clears the ring-finger knuckle -->
                          <geom name="rl_dg_5_1_col" type="box" size="0.0172 0.02325 0.0230" pos="-0.006 -0.01675 0.0105"/>
                          <body name="rl_dg_5_2" pos="0 -0.028 0.0381">
                            <inertial mass="0.0164" pos="-0.0005 0.0005 0.0155" diaginertia="3.3e-06 3.3e-06 1.4e-06"/>
                            <joint name="rj_dg_5_2" axis="1 0 0" range="-0.26180 1.570796"/>
                            <geom name="rl_dg_5_2_col" type="capsule" size="0.0105" fromto="0 0 0.0035 0 0 0.0275"/>
                            <body name="rl_dg_5_3" pos="0 0 0.031">
                              <inertial mass="0.0362" pos="0 0 0.0148" diaginertia="1.06e-05 1.01e-05 2.6e-06"/>
                              <joint name="rj_dg_5_3" axis="0 1 0" range="-1.570796 1.570796"/>
                              <geom name="rl_dg_5_3_col" type="capsule" size="0.010" fromto="0 0 0.0005 0 0 0.0353"/>
                              <body name="rl_dg_5_4" pos="0 0 0.0388">
                                <inertial mass="0.0555" pos="-0.00002 -0.00018 0.0210" diaginertia="2.0e-05 1.94e-05 4.0e-06"/>
                                <joint name="rj_dg_5_4" axis="0 1 0" range="-1.570796 1.570796"/>
                                <geom name="rl_dg_5_4_col" type="capsule" size="0.0095" fromto="0 0 0.0005 0 0 0.028"/>
                                <geom name="rl_dg_5_tip_col" class="dg5f_tip" fromto="0 0 0.038 0 0 0.0429"/>
                                <site name="tip_little" pos="0.0094 0 0.0443"/>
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
    <!-- arm: the base is welded to the world, so MuJoCo's parent-child filter does not cover it -->
    <exclude body1="ur5e_base" body2="shoulder_link"/>
    <!-- hand mount / wrist housing against the flange link (also welded, listed for clarity) -->
    <exclude body1="wrist_3_link" body2="rl_dg_mount"/>
    <exclude body1="wrist_3_link" body2="rl_dg_base"/>
    <!-- thumb metacarpal sits inside the wrist housing and the palm -->
    <exclude body1="rl_dg_1_1" body2="rl_dg_base"/>
    <exclude body1="rl_dg_1_1" body2="rl_dg_palm"/>
    <!-- the short thumb rotation link 1_2 turns about an axis inside the housing's footprint -->
    <exclude body1="rl_dg_1_2" body2="rl_dg_base"/>
    <!-- finger knuckle housings and the little-finger fold link are embedded in the palm -->
    <exclude body1="rl_dg_palm" body2="rl_dg_2_1"/>
    <exclude body1="rl_dg_palm" body2="rl_dg_3_1"/>
    <exclude body1="rl_dg_palm" body2="rl_dg_4_1"/>
    <exclude body1="rl_dg_palm" body2="rl_dg_5_1"/>
  </contact>

  <actuator>
    <!-- arm, base -> flange -->
    <motor name="shoulder_pan_motor" joint="shoulder_pan" class="ur5e_size3"/>
    <motor name="shoulder_lift_motor" joint="shoulder_lift" class="ur5e_size3"/>
    <motor name="elbow_motor" joint="elbow" class="ur5e_size3"/>
    <motor name="wrist_1_motor" joint="wrist_1" class="ur5e_size1"/>
    <motor name="wrist_2_motor" joint="wrist_2" class="ur5e_size1"/>
    <motor name="wrist_3_motor" joint="wrist_3" class="ur5e_size1"/>
    <!-- hand: thumb, index, middle, ring, little; joints 1..4 each; 1.5 N m -->
    <motor name="rj_dg_1_1_motor" joint="rj_dg_1_1" class="dg5f"/>
    <motor name="rj_dg_1_2_motor" joint="rj_dg_1_2" class="dg5f"/>
    <motor name="rj_dg_1_3_motor" joint="rj_dg_1_3" class="dg5f"/>
    <motor name="rj_dg_1_4_motor" joint="rj_dg_1_4" class="dg5f"/>
    <motor name="rj_dg_2_1_motor" joint="rj_dg_2_1" class="dg5f"/>
    <motor name="rj_dg_2_2_motor" joint="rj_dg_2_2" class="dg5f"/>
    <motor name="rj_dg_2_3_motor" joint="rj_dg_2_3" class="dg5f"/>
    <motor name="rj_dg_2_4_motor" joint="rj_dg_2_4" class="dg5f"/>
    <motor name="rj_dg_3_1_motor" joint="rj_dg_3_1" class="dg5f"/>
    <motor name="rj_dg_3_2_motor" joint="rj_dg_3_2" class="dg5f"/>
    <motor name="rj_dg_3_3_motor" joint="rj_dg_3_3" class="dg5f"/>
    <motor name="rj_dg_3_4_motor" joint="rj_dg_3_4" class="dg5f"/>
    <motor name="rj_dg_4_1_motor" joint="rj_dg_4_1" class="dg5f"/>
    <motor name="rj_dg_4_2_motor" joint="rj_dg_4_2" class="dg5f"/>
    <motor name="rj_dg_4_3_motor" joint="rj_dg_4_3" class="dg5f"/>
    <motor name="rj_dg_4_4_motor" joint="rj_dg_4_4" class="dg5f"/>
    <motor name="rj_dg_5_1_motor" joint="rj_dg_5_1" class="dg5f"/>
    <motor name="rj_dg_5_2_motor" joint="rj_dg_5_2" class="dg5f"/>
    <motor name="rj_dg_5_3_motor" joint="rj_dg_5_3" class="dg5f"/>
    <motor name="rj_dg_5_4_motor" joint="rj_dg_5_4" class="dg5f"/>
  </actuator>

  <custom>
    <!-- Home configuration in ACTUATOR order (6 arm + 20 hand), found by damped-least-squares IK on
         site "ee": palm origin at world (0.45, 0, 1.00) (0.25 m above the table top), palm normal
         (ee x) = -world z, fingers (ee z) = +world x. Arm: elbow up, wrist_2 1.06 rad from its
         singularity, elbow 0.76 rad from its +-pi limit. Hand: mildly flexed, every joint >= 0.35 rad
         from both limits; index spread away from the middle finger, little finger folded 0.36 (the
         least the 0.35 margin allows) and spread 0.8 so it clears the ring finger. Home, and home
         with +0.3 rad on every hand joint at once, are contact-free. -->
    <numeric name="ur5e_dg5f_home" size="26"
             data="-2.0773 -1.7481 2.3793 -0.6313 1.0643 3.1416
                   0.45 -1.10 0.35 0.35
                   -0.19 0.45 0.40 0.35
                   0.00 0.45 0.40 0.35
                   0.10 0.45 0.40 0.35
                   0.36 0.80 0.40 0.35"/>
  </custom>
</mujoco>
